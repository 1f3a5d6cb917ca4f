"""Sequence numbers per mower boot: which samples are new, which never arrived, and asking the agent to
replay those (after a link or backend outage)."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from backend.fleet.live_state import FleetState, MowerLive
from protocol import keys
from protocol.messages import ReplayRequest, encode

log = logging.getLogger("mowfleet.fleet")

MAX_MISSING = 50_000  # sequence numbers awaited per mower at most
REPLAY_BATCH = 500  # sequence numbers asked for per replay request


def note_missing(m: MowerLive, first: int, stop: int) -> None:
    """Sequence numbers first..stop-1 are awaited, as far as MAX_MISSING leaves room for."""
    if first < stop and len(m.missing) < MAX_MISSING:
        m.missing.update(range(first, min(stop, first + MAX_MISSING - len(m.missing))))


def accept_seq(m: MowerLive, boot: str, seq: int) -> bool:
    """True for a sample not seen before; notes gaps to fill."""
    if m.boot != boot:
        m.new_boot(boot)
    if seq > m.seen_max:
        note_missing(m, m.seen_max + 1, seq)
        m.seen_max = seq
        if not m.missing:
            m.contiguous = seq
    elif seq in m.missing:
        missing = m.missing
        missing.discard(seq)
        if seq == m.contiguous + 1:  # the oldest gap shrank: walk up to the next one (amortised O(1))
            c, top = seq, m.seen_max
            while c < top and c + 1 not in missing:
                c += 1
            m.contiguous = c
    else:
        return False
    return True


def heard_up_to(m: MowerLive, boot: str, last_seq: int) -> bool:
    """The agent says it sent up to `last_seq` in `boot`: what never arrived is awaited. True when some is."""
    if m.boot != boot or last_seq <= m.seen_max:
        return False
    note_missing(m, m.seen_max + 1, last_seq + 1)
    m.seen_max = last_seq
    return True


class GapFiller:
    """Asks the agent for the telemetry it kept that never arrived, and hands the replies to ingest."""

    def __init__(self, state: FleetState, ingest: Callable[[list[tuple[str, bytes]]], None]) -> None:
        self.state = state
        self.ingest = ingest

    async def fill(self, mower_id: str) -> None:
        """Ranges of at most REPLAY_BATCH samples, oldest first. What the agent answers it no longer has (its
        ring is bounded) stops being awaited; no answer at all leaves the gap for the next attempt."""
        m = self.state.mowers[mower_id]
        if m.replaying or not m.missing or self.state.link is None:
            return
        m.replaying = True
        try:
            while m.missing:
                if not await self._replay_oldest(m):
                    return
        except Exception:
            log.exception("gap filling for %s failed", mower_id)
        finally:
            m.replaying = False

    async def _replay_oldest(self, m: MowerLive) -> bool:
        """One replay request for the oldest gap; False when the agent did not answer."""
        link = self.state.running_link()
        first = min(m.missing)
        last = min(max(m.missing), first + REPLAY_BATCH - 1)
        req = ReplayRequest(boot=m.boot or "", first_seq=first, last_seq=last)
        replies = await asyncio.to_thread(
            link.query, keys.replay(m.id), encode(req), self.state.settings.command_timeout_s * 2
        )
        if not replies:
            return False
        for payload in replies:
            self.ingest([(m.id, line) for line in payload.splitlines() if line])
        gone = [s for s in range(first, last + 1) if s in m.missing]
        if gone:
            log.warning("mower %s no longer has %d samples (%d..%d)", m.id, len(gone), first, last)
            m.missing.difference_update(gone)
        m.contiguous = (min(m.missing) - 1) if m.missing else m.seen_max
        return True
