"""The fleet service: the one object the API and the scheduler use to reach the mowers.

It runs on the backend's event loop and owns the long-running tasks and the lock under which missions'
states change; the work itself is done by one module per concern (docs/ARCHITECTURE.md, "Where each
concern lives"):

- `live_state`: what is known of each mower and each mission on a mower right now;
- `intake`: samples from the link into the live state, the live hub and the track buffer;
- `sequences`: sequence numbers per mower boot, and replaying what never arrived;
- `track_store`: track points and snapshots written to the database in batches;
- `reconcile`: the agents' events applied in order, and a mower's status reconciled when it appears;
- `active_missions`: live coverage of the missions on a mower;
- `dispatch`: mission orders and commands, acknowledged and audited;
- `presence`: online and offline as live clients see it;
- `profile_questions`: asking a mower for its vehicle profile.

With ``MOWFLEET_REPLICA_ID`` set it is one of several replicas (`backend/fleet/replica.py`, leases in
`backend/fleet/lease.py`): the parts store and control only the mowers it leases (`FleetState.mine`), and
dispatch and commands for another replica's mower are routed to that replica.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import deque
from collections.abc import Coroutine
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings
from backend.fleet.active_missions import ActiveMissions
from backend.fleet.dispatch import Dispatcher
from backend.fleet.errors import FleetError
from backend.fleet.hub import LiveHub
from backend.fleet.intake import Intake
from backend.fleet.lease import LeaseManager
from backend.fleet.link import FleetLink
from backend.fleet.live_state import FleetState, MowerLive
from backend.fleet.presence import presence_loop
from backend.fleet.profile_questions import ProfileQuestions
from backend.fleet.reconcile import Reconciler
from backend.fleet.replica import Replica
from backend.fleet.sequences import GapFiller
from backend.fleet.track_store import TrackStore
from protocol.messages import CommandName, Event, Reply

__all__ = ["FleetError", "FleetService", "MowerLive"]


class FleetService:
    def __init__(self, settings: Settings, session_factory: sessionmaker[Session], hub: LiveHub) -> None:
        self.settings = settings
        self.state = FleetState(settings, session_factory, hub)
        # held while missions' states change: dispatch, mission commands, events and reconciliation
        self._state_lock = asyncio.Lock()
        self._events: asyncio.Queue[Event] = asyncio.Queue()  # events from the agents, applied in order
        self._tasks: list[asyncio.Task] = []  # the long-running loops, from start() to stop()
        self._background: set[asyncio.Task] = set()  # reconciliation, gap filling, profile questions
        self.tracks = TrackStore(self.state)
        self.missions = ActiveMissions(self.state)
        self.profiles = ProfileQuestions(self.state)
        self.intake = Intake(
            self.state,
            self.tracks,
            self._events,
            on_alive=lambda mower_id: self.spawn(self.reconcile(mower_id)),
            on_gap=lambda mower_id: self.spawn(self.gaps.fill(mower_id)),
            on_profile=self._ask_profile,
        )
        self.gaps = GapFiller(self.state, self.intake.ingest_batch)
        self.reconciler = Reconciler(
            self.state, self.missions, self.profiles, self.gaps, self._state_lock, self._events
        )
        self.dispatcher = Dispatcher(self.state, self.missions)

    # -- life cycle -----------------------------------------------------------------------------------
    async def start(self) -> None:
        s = self.settings
        self.state.loop = asyncio.get_running_loop()
        await asyncio.to_thread(self.reconciler.load)
        self.state.link = await asyncio.to_thread(
            FleetLink,
            s.zenoh_mode,
            s.zenoh_listen,
            s.zenoh_connect,
            s.zenoh_user,
            s.zenoh_password,
            s.zenoh_tls(),
        )
        if s.replica_id:
            lease = LeaseManager(s.replica_id, self.state.sf, s.lease_ttl_s, s.lease_renew_s)
            self.state.replica = Replica(self, lease)
            await self.state.replica.start()  # owns a share of the fleet before the first sample is taken in
        self._tasks = [
            asyncio.create_task(self.intake.loop(), name="ingest"),
            asyncio.create_task(self.tracks.flush_loop(), name="flush"),
            asyncio.create_task(presence_loop(self.state), name="presence"),
            asyncio.create_task(self.reconciler.events_worker(), name="events"),
        ]

    async def stop(self) -> None:
        if self.replica is not None:
            await self.replica.stop()
        tasks = [*self._tasks, *self._background]
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        while self.intake.drain():
            pass
        await self.flush(all_mowers=True)
        if self.replica is not None:
            await self.replica.release()  # the leases go back at once, after the last flush
        self.profiles.close()
        if self.state.link is not None:
            await asyncio.to_thread(self.state.link.close)
            self.state.link = None

    def spawn(self, coro: Coroutine[Any, Any, None]) -> None:
        """Runs `coro` as a task of the service's (kept until it ends; cancelled at stop)."""
        task = asyncio.get_running_loop().create_task(coro)
        self._background.add(task)
        task.add_done_callback(self._background.discard)

    def _ask_profile(self, m: MowerLive, mono: float) -> None:
        if self.profiles.take_turn(m, mono):
            self.spawn(self.profiles.ask(m.id))

    # -- what the API and the scheduler use -----------------------------------------------------------
    # `relayed`: asked by the replica that does not own the mower (backend/fleet/replica.py), so done here
    async def dispatch(self, mission_id: int, user: str, relayed: bool = False) -> None:
        """Sends a pending mission to its mower (FleetError when it cannot be done)."""
        if await self._routed(mission_id, {"op": "dispatch", "user": user}, relayed):
            return
        async with self._state_lock:
            await self.dispatcher.dispatch(mission_id, user)

    async def mission_command(
        self, mission_id: int, name: CommandName, user: str, relayed: bool = False
    ) -> None:
        """Pauses, resumes or aborts a mission (FleetError when it cannot be done)."""
        request = {"op": "mission_command", "name": name.value, "user": user}
        if await self._routed(mission_id, request, relayed):
            return
        async with self._state_lock:
            await self.dispatcher.mission_command(mission_id, name, user)

    async def command(
        self,
        mower_id: str,
        name: CommandName,
        user: str,
        mission_id: int | None = None,
        relayed: bool = False,
        **params: Any,
    ) -> Reply:
        """Sends a command and waits for the agent's acknowledgement (audited either way)."""
        if self.replica is not None and not relayed:
            routed = await self.replica.route_command(mower_id, name, user, mission_id, params)
            if routed is not None:
                return routed
        return await self.dispatcher.command(mower_id, name, user, mission_id=mission_id, **params)

    async def _routed(self, mission_id: int, request: dict[str, Any], relayed: bool) -> bool:
        """True when another replica owns the mission's mower and did what was asked."""
        if self.replica is None or relayed:
            return False
        return await self.replica.route_mission(mission_id, request)

    async def reconcile(self, mower_id: str) -> None:
        await self.reconciler.reconcile(mower_id)

    async def flush(self, all_mowers: bool = False) -> None:
        await self.tracks.flush(all_mowers)

    def is_online(self, mower_id: str) -> bool:
        return self.state.is_online(mower_id)

    def set_approved(self, mower_id: str, approved: bool) -> None:
        self.state.set_approved(mower_id, approved)

    def live_coverage(self, mission_id: int) -> float | None:
        return self.missions.coverage(mission_id)

    def telemetry_of(self, mower_id: str) -> dict[str, Any] | None:
        m = self.state.mowers.get(mower_id)
        return m.telemetry if m else None

    # -- counters and state, for monitoring -----------------------------------------------------------
    @property
    def replica(self) -> Replica | None:
        """This backend as one of several replicas (None: the only backend)."""
        return self.state.replica

    @property
    def link(self) -> FleetLink | None:
        return self.state.link

    @property
    def hub(self) -> LiveHub:
        return self.state.hub

    @property
    def mowers(self) -> dict[str, MowerLive]:
        return self.state.mowers

    @property
    def stats(self) -> dict[str, int]:
        return self.state.stats

    @property
    def latency_ms(self) -> deque[float]:
        return self.state.latency_ms

    @property
    def unapproved(self) -> int:
        return self.state.unapproved

    @property
    def rows(self) -> deque[tuple]:
        return self.tracks.rows

    @property
    def db_ok(self) -> bool:
        return self.tracks.db_ok
