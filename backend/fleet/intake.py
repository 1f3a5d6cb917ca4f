"""Samples from the link into the live state: events and presence changes, then telemetry in batches.

Each turn of the ingest loop drains the link's queue: events are checked and queued for the reconciler,
liveliness changes update presence, and a batch of telemetry is decoded (`backend/fleet/ingest.py`),
checked against each mower's sequence numbers, applied to its live state, stamped into the live coverage
of its mission, kept as track points and fanned out to the live hub in one pass.

One of several replicas takes in every mower's samples, but stores, reconciles and follows only the mowers
it owns (`FleetState.mine`): another replica's mower updates the live state and the live feed alone, and
its events are kept by the replica for a take-over (docs/ARCHITECTURE.md, "Scaling out").
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable

from backend.fleet.hub import telemetry_suffix
from backend.fleet.ingest import (
    FAST_DECODE_ERRORS,
    WireTelemetry,
    decode_telemetry_slow,
    decode_wire,
    encode_telemetry,
)
from backend.fleet.link import Incoming
from backend.fleet.live_state import ActiveMission, FleetState, MowerLive
from backend.fleet.presence import token_changed
from backend.fleet.sequences import accept_seq
from backend.fleet.track_store import TrackStore
from protocol.messages import MAX_EVENT_BYTES, MAX_TELEMETRY_BYTES, Event, ProtocolError, decode

log = logging.getLogger("mowfleet.fleet")

# Events and telemetry samples handled per turn of the event loop (a few ms of work at most): requests and
# WebSocket senders run between turns.
DRAIN_CHUNK = 64
TELEMETRY_CHUNK = 256
INGEST_PAUSE_S = 0.01
REFUSAL_LOG_EVERY_S = 10.0


class Intake:
    def __init__(
        self,
        state: FleetState,
        tracks: TrackStore,
        events: asyncio.Queue[Event],
        *,
        on_alive: Callable[[str], None],
        on_gap: Callable[[str], None],
        on_profile: Callable[[MowerLive, float], None],
    ) -> None:
        """`on_alive(mower_id)`: its liveliness token appeared; `on_gap(mower_id)`: samples are missing;
        `on_profile(mower, monotonic now)`: its vehicle profile of this boot is not stored yet."""
        self.state = state
        self.tracks = tracks
        self.events = events
        self.on_alive = on_alive
        self.on_gap = on_gap
        self.on_profile = on_profile
        self._refusals: dict[tuple[str, str], tuple[float, int]] = {}  # last report, refusals since

    async def loop(self) -> None:
        while True:
            full = self.drain() >= TELEMETRY_CHUNK
            # a full chunk: more is waiting, go on as soon as requests and WebSocket senders had their turn;
            # else let a batch gather (INGEST_PAUSE_S): a turn's cost, and each client's frames, are paid
            # per batch rather than per sample
            await asyncio.sleep(0 if full else INGEST_PAUSE_S)

    def drain(self, limit: int = DRAIN_CHUNK) -> int:
        """One turn of ingest: waiting events and presence changes, then a batch of telemetry."""
        link = self.state.link
        if link is None:
            return 0
        n = 0
        inbox = link.inbox
        while n < limit:
            try:
                item = inbox.get_nowait()
            except Exception:
                break
            n += 1
            try:
                self._handle(item)
            except Exception:  # one bad sample must never stop ingest
                self.state.stats["invalid"] += 1
                log.exception("could not handle a %s sample from %s", item.kind, item.mower_id)
        samples = link.take_telemetry(TELEMETRY_CHUNK)
        self.ingest_batch(samples)
        return n + len(samples)

    def _handle(self, item: Incoming) -> None:
        if self.state.refuses(item.mower_id):
            return
        if item.kind == "event":
            self._on_event(item)
        elif item.kind == "alive":
            token_changed(self.state, item.mower_id, True)
            if self.state.owns(item.mower_id):  # another replica's mower is reconciled by its owner
                self.on_alive(item.mower_id)
        elif item.kind == "gone":
            token_changed(self.state, item.mower_id, False)

    def _on_event(self, item: Incoming) -> None:
        try:
            ev = decode(Event, item.payload, MAX_EVENT_BYTES)
        except ProtocolError as exc:
            self.state.stats["invalid"] += 1
            self._refused(item, str(exc))
            return
        if ev.mower_id != item.mower_id:
            self.state.stats["invalid"] += 1
            self._refused(item, f"it claims to be from {ev.mower_id[:64]!r}")
            return
        if self.state.owns(ev.mower_id):  # the owner stores it and relays it to the other replicas' clients
            self.events.put_nowait(ev)
        elif self.state.replica is not None:
            self.state.replica.heard(ev)  # kept a while: applied if this replica takes the mower over

    # -- telemetry ------------------------------------------------------------------------------------
    def ingest_batch(self, samples: list[tuple[str, bytes]]) -> None:
        """Telemetry samples (mower id from the key, payload) in the order they came: decoded, checked,
        applied to each mower's live state, kept as track points and fanned out to live clients in one
        pass, with one hand-over to the hub and one to the track buffer for the whole batch."""
        if not samples:
            return
        stats = self.state.stats
        stats["received"] += len(samples)
        batch = _Batch(time.time(), time.monotonic())
        mine = self.state.mine()  # the samples of mowers another replica owns go to the live feed only
        ingested = replayed = live_only = 0
        for mower_id, payload in samples:
            try:
                t = self._decode(mower_id, payload, batch.now)
                m = self._admit(mower_id, t) if t is not None else None
                if t is None or m is None:
                    continue
                if mine is not None and mower_id not in mine:
                    live_only += 1
                    _show(m, t, batch)
                    continue
                ingested += 1
                replayed += t.replayed
                self._apply(m, t, batch)
            except Exception:  # one bad sample must never stop ingest
                stats["invalid"] += 1
                log.exception("could not handle a telemetry sample from %s", mower_id)
        stats["ingested"] += ingested
        stats["replayed"] += replayed
        stats["live_only"] += live_only
        self.state.latency_ms.extend(batch.latencies)
        self.tracks.extend(batch.kept)
        self.state.hub.publish_batch(batch.messages)

    def _decode(self, mower_id: str, payload: bytes, now: float) -> WireTelemetry | None:
        """The sample, or None (counted and logged) when it is malformed or claims another mower's id."""
        try:
            # msgspec, in C: every sample a real agent sends; else the slow path, which says what is wrong
            t = decode_wire(payload) if len(payload) <= MAX_TELEMETRY_BYTES else None
        except FAST_DECODE_ERRORS:
            t = None
        if t is None:
            try:
                t = decode_telemetry_slow(payload)
            except ProtocolError as exc:
                self.state.stats["invalid"] += 1
                self._refused(Incoming("telemetry", mower_id, b"", now), str(exc))
                return None
        if t.mower_id != mower_id:
            self.state.stats["invalid"] += 1
            self._refused(
                Incoming("telemetry", mower_id, b"", now), f"it claims to be from {t.mower_id[:64]!r}"
            )
            return None
        return t

    def _admit(self, mower_id: str, t: WireTelemetry) -> MowerLive | None:
        """The mower of a sample it has not had before, else None (a duplicate or a refused new mower)."""
        m = self.state.mowers.get(mower_id)
        if m is None:
            m = self.state.admit(mower_id)
            if m is None:
                return None
        seq = t.seq
        if m.boot == t.boot and seq == m.seen_max + 1 and not m.missing:
            m.seen_max = m.contiguous = seq  # the next one, as nearly every sample is
        elif not accept_seq(m, t.boot, seq):
            self.state.stats["duplicates"] += 1
            return None
        return m

    def _apply(self, m: MowerLive, t: WireTelemetry, batch: _Batch) -> None:
        """A new sample: the mower's live state, its track point, its mission's coverage, its live message."""
        if m.profile_boot != t.boot and batch.mono >= m.profile_next and m.alive:
            self.on_profile(m, batch.mono)  # only a mower that is there is asked (as for gaps)
        text = encode_telemetry(t).decode()
        newest = m.telemetry_json is None or t.t >= m.telemetry_t or not t.replayed
        if newest:
            m.set_telemetry(text, t.t)
            m.last_seen = batch.now
        m.dirty = True
        if m.missing and not m.replaying and m.alive:
            self.on_gap(m.id)
        row = self.tracks.row(m, t)
        if row is not None:
            batch.kept.append(row)
        am = self.state.active.get(t.mission_id) if t.mission_id is not None else None
        if am is not None and am.mower_id == m.id and t.x is not None and t.y is not None:
            _stamp(am, t, t.x, t.y, newest)
            batch.messages.append((m.prefix + text + telemetry_suffix(am.coverage.fraction), m.id))
        else:
            batch.messages.append((m.prefix + text + "}", m.id))
        batch.latencies.append((batch.now - t.t) * 1000.0)

    def _refused(self, item: Incoming, why: str) -> None:
        """Log a refused sample: the first of each mower and kind, then one line per 10 s with a count."""
        key = (item.mower_id, item.kind)
        now = time.monotonic()
        last, quiet = self._refusals.get(key, (0.0, 0))
        if now - last < REFUSAL_LOG_EVERY_S:
            self._refusals[key] = (last, quiet + 1)
            return
        if len(self._refusals) > 10_000:  # made-up ids must not grow this either
            self._refusals.clear()
        more = f" ({quiet} more refused since the last report)" if quiet else ""
        log.warning("%s from %s refused: %s%s", item.kind, item.mower_id, why, more)
        self._refusals[key] = (now, 0)


class _Batch:
    """What one batch of telemetry hands on: live messages, track points, latencies; and its clock."""

    __slots__ = ("kept", "latencies", "messages", "mono", "now")

    def __init__(self, now: float, mono: float) -> None:
        self.now, self.mono = now, mono
        self.messages: list[tuple[str, str | None]] = []
        self.kept: list[tuple] = []
        self.latencies: list[float] = []


def _show(m: MowerLive, t: WireTelemetry, batch: _Batch) -> None:
    """A sample of a mower another replica owns: its live state and its live message, nothing stored (its
    owner stores it, follows its mission and fills its gaps); the message has its mission's covered fraction
    as the owner last relayed it."""
    text = encode_telemetry(t).decode()
    if t.t >= m.telemetry_t or not t.replayed:
        m.set_telemetry(text, t.t)
        m.last_seen = batch.now
    covered = m.covered
    if covered is not None and covered[0] == t.mission_id:
        batch.messages.append((m.prefix + text + telemetry_suffix(covered[1]), m.id))
    else:
        batch.messages.append((m.prefix + text + "}", m.id))


def _stamp(am: ActiveMission, t: WireTelemetry, x: float, y: float, newest: bool) -> None:
    """The sample into its mission's live coverage (and, when it is the newest, the mission's progress)."""
    if t.cutting:
        am.coverage.add(x, y)
    else:
        am.coverage.lift()
    if newest:
        am.progress = t.progress
        am.segment = t.segment or 0
    am.dirty = True
