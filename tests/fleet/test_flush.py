"""Writing buffered track points: what arrives while a batch is written, and a full buffer."""

from __future__ import annotations

import asyncio
import threading

from sqlalchemy import create_engine, select
from sqlalchemy.orm import sessionmaker

from backend.db.models import TrackPoint
from backend.fleet import track_store
from backend.fleet.hub import LiveHub
from backend.fleet.service import FleetService, MowerLive
from protocol.messages import Telemetry


def _telemetry(seq: int) -> Telemetry:
    return Telemetry(mower_id="m1", boot="b1", seq=seq, t=float(seq), lon=8.5, lat=47.3 + seq * 1e-5)


def test_points_dropped_for_room_during_a_slow_write_are_the_unwritten_ones_and_are_counted(
    settings, monkeypatch
):
    """The buffer fills up while a batch is being written: the batch is written whole, the points the
    full buffer drops are counted as dropped, and every other point is written at the next flush."""
    monkeypatch.setattr(track_store, "MAX_BUFFERED_ROWS", 10)
    engine = create_engine(settings.database_url)
    every_sample = settings.model_copy(update={"track_resolution_m": 0.0})
    fleet = FleetService(every_sample, sessionmaker(engine), LiveHub())
    mower = MowerLive(id="m1")
    write = fleet.tracks.write
    writing, release = threading.Event(), threading.Event()

    def slow_write(*args):
        writing.set()
        assert release.wait(10)
        write(*args)

    fleet.tracks.write = slow_write

    async def scenario() -> None:
        for seq in range(8):
            fleet.tracks.keep(mower, _telemetry(seq))
        first = asyncio.create_task(fleet.flush())
        await asyncio.to_thread(writing.wait, 10)
        for seq in range(8, 13):  # 8 being written + 5 new > 10: room is made
            fleet.tracks.keep(mower, _telemetry(seq))
        release.set()
        await first
        fleet.tracks.write = write
        await fleet.flush()

    asyncio.run(scenario())
    with sessionmaker(engine)() as db:
        stored = sorted(db.scalars(select(TrackPoint.seq).where(TrackPoint.boot == "b1")))
    engine.dispose()
    assert stored[:8] == list(range(8)), "the batch being written was written whole"
    assert fleet.stats["stored"] == len(stored)
    assert len(stored) + fleet.stats.get("dropped", 0) == 13, f"points vanished uncounted: stored {stored}"
    assert stored[8:] == [11, 12], "the oldest points not yet written were the ones dropped"
    assert fleet.stats["dropped"] == 3
    assert not fleet.rows


def test_a_batch_larger_than_the_room_left_keeps_the_newest_points_and_counts_the_rest(settings, monkeypatch):
    """Ingest hands a whole batch to the buffer at once: when it does not fit, the oldest points go, the
    batch's own first ones included, just as if they had come one by one."""
    monkeypatch.setattr(track_store, "MAX_BUFFERED_ROWS", 10)
    every_sample = settings.model_copy(update={"track_resolution_m": 0.0})
    fleet = FleetService(every_sample, session_factory=None, hub=LiveHub())

    def batch(seqs: range) -> list[tuple[str, bytes]]:
        return [("m1", _telemetry(seq).model_dump_json().encode()) for seq in seqs]

    async def scenario() -> None:
        fleet.intake.ingest_batch(batch(range(6)))
        fleet.intake.ingest_batch(batch(range(6, 21)))  # 6 buffered + 15 new > 10

    asyncio.run(scenario())
    assert [row[3] for row in fleet.rows] == list(range(11, 21))
    assert fleet.stats["dropped"] == 11
    assert fleet.stats["ingested"] == 21
