"""A large fleet's telemetry snapshots are written spread over the flushes, each mower once per period."""

from collections import Counter

from backend.config import Settings
from backend.fleet.hub import LiveHub
from backend.fleet.service import FleetService, MowerLive


def test_each_mower_is_written_once_per_period_and_the_writes_are_spread():
    fleet = FleetService(Settings(mower_snapshot_s=5.0), session_factory=None, hub=LiveHub())
    fleet.state.mowers = {f"m{i}": MowerLive(id=f"m{i}") for i in range(1000)}
    written: Counter[str] = Counter()
    per_flush = []
    for k in range(100):  # 50 s of flushes every 0.5 s, every mower with new telemetry each time
        for m in fleet.mowers.values():
            m.dirty = True
        due = fleet.tracks.snapshots_due(1000.0 + 0.5 * k, all_mowers=False)
        for m in due:
            m.dirty = False
            written[m.id] += 1
        per_flush.append(len(due))
    assert set(written.values()) <= {9, 10}  # 50 s / 5 s; the first comes at its phase in the period
    assert max(per_flush) < 250  # never the whole fleet in one write (1000 / 10 flushes = 100 on average)


def test_stopping_writes_every_dirty_mower_at_once():
    fleet = FleetService(Settings(mower_snapshot_s=5.0), session_factory=None, hub=LiveHub())
    fleet.state.mowers = {f"m{i}": MowerLive(id=f"m{i}", dirty=i % 2 == 0) for i in range(100)}
    due = fleet.tracks.snapshots_due(1000.0, all_mowers=True)
    assert sorted(m.id for m in due) == sorted(f"m{i}" for i in range(0, 100, 2))
