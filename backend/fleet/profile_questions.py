"""Asking a mower's status for its vehicle profile, and storing what it announces (and its home point).

A mower whose profile is not stored yet is asked again after PROFILE_RETRY_S, then after twice as long each
time it leaves the question unanswered, up to PROFILE_RETRY_MAX_S; a new boot starts over.
"""

from __future__ import annotations

import asyncio
import logging
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

from backend.db.models import MowerRecord
from protocol import keys
from protocol.messages import MAX_EVENT_BYTES, ProtocolError, Status, decode

if TYPE_CHECKING:
    from backend.fleet.live_state import FleetState, MowerLive

log = logging.getLogger("mowfleet.fleet")

PROFILE_RETRY_S = 5.0
PROFILE_RETRY_MAX_S = 60.0


class ProfileQuestions:
    def __init__(self, state: FleetState) -> None:
        self.state = state
        # Status questions for vehicle profiles wait on a thread of their own, one at a time: a fleet of
        # mowers that leave them unanswered never holds the worker threads that database writes,
        # dispatches and commands wait for.
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="profile-query")

    def take_turn(self, m: MowerLive, mono: float) -> bool:
        """True when the mower is to be asked now (then its next question waits longer): one question at a
        time, less and less often while it goes unanswered (a mower that never answers costs a query a
        minute, not one per sample)."""
        if m.profile_asking:
            return False
        m.profile_asking = True
        m.profile_next = mono + m.profile_wait
        m.profile_wait = min(2 * m.profile_wait, PROFILE_RETRY_MAX_S)
        return True

    async def ask(self, mower_id: str) -> None:
        """The mower's vehicle profile, from its status (retried with later telemetry if unanswered)."""
        try:
            await self.query(mower_id)
        finally:
            m = self.state.mowers.get(mower_id)
            if m is not None:
                m.profile_asking = False

    async def query(self, mower_id: str) -> None:
        link = self.state.link
        if link is None:
            return
        try:
            replies = await asyncio.get_running_loop().run_in_executor(
                self._executor,
                link.query,
                keys.status(mower_id),
                b"{}",
                self.state.settings.command_timeout_s,
            )
            st = decode(Status, replies[0], MAX_EVENT_BYTES) if replies else None
        except ProtocolError as exc:
            log.warning("status from %s refused: %s", mower_id, exc)
            return
        except Exception:
            log.exception("status query to %s failed", mower_id)
            return
        if st is not None and st.vehicle is not None:
            await asyncio.to_thread(self.store, mower_id, st)

    def store(self, mower_id: str, st: Status) -> None:
        """The vehicle profile the status announces, stored with the mower (a worker thread's call)."""
        if st.vehicle is None:
            return
        with self.state.sf() as db:
            record = db.get(MowerRecord, mower_id)
            announced = st.vehicle.api()
            if record is not None and record.vehicle != announced:
                record.vehicle = announced
                db.commit()
            if record is not None and mower_id in self.state.mowers:
                self.state.mowers[mower_id].profile_boot = st.boot
                self.state.mowers[mower_id].home = st.home

    def close(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)
