"""Missions kept in line with what the mowers say: the state loaded at start, the agents' events applied
in order, and a mower's status reconciled when it (re)appears (after a restart of either side)."""

from __future__ import annotations

import asyncio
import json
import logging

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend import audit
from backend.db.models import Alert, MissionRecord, MowerRecord, PlanRecord, TrackPoint
from backend.fleet.active_missions import ActiveMissions
from backend.fleet.live_state import FleetState, MowerLive
from backend.fleet.missions import can_transition, transition
from backend.fleet.profile_questions import ProfileQuestions
from backend.fleet.sequences import GapFiller, heard_up_to
from backend.fleet.way_back import is_way_back
from protocol import keys
from protocol.live import LiveAlert
from protocol.messages import MAX_EVENT_BYTES, Event, EventKind, MissionState, ProtocolError, Status, decode
from protocol.mission_states import ON_MOWER, TERMINAL

log = logging.getLogger("mowfleet.fleet")

# a mission still pending that the mower reports in one of these states was dispatched after all
_PROVES_DISPATCH = (MissionState.running, MissionState.paused, MissionState.completed)


class Reconciler:
    def __init__(
        self,
        state: FleetState,
        missions: ActiveMissions,
        profiles: ProfileQuestions,
        gaps: GapFiller,
        lock: asyncio.Lock,
        events: asyncio.Queue[Event],
    ) -> None:
        self.state = state
        self.missions = missions
        self.profiles = profiles
        self.gaps = gaps
        self.lock = lock  # held while the missions' states change (dispatch and commands hold it too)
        self.events = events

    # -- the starting point ---------------------------------------------------------------------------
    def load(self) -> None:
        """Mowers and unfinished missions from the database (a worker thread's call)."""
        state = self.state
        with state.sf() as db:
            for m in db.scalars(select(MowerRecord)):
                state.unapproved += 0 if m.approved else 1
                state.mowers[m.id] = _mower_from_record(db, m)
            for mission in db.scalars(select(MissionRecord).where(MissionRecord.state.in_(ON_MOWER))):
                self.missions.activate(db, mission)

    # -- events ---------------------------------------------------------------------------------------
    async def events_worker(self) -> None:
        """Events are applied one at a time, in order, and never in the middle of a dispatch or command."""
        while True:
            ev = await self.events.get()
            try:
                async with self.lock:
                    await asyncio.to_thread(self.apply_event, ev)
            except Exception:
                log.exception("applying event %s from %s failed", ev.code, ev.mower_id)

    def apply_event(self, ev: Event) -> None:
        with self.state.sf() as db:
            if ev.kind == EventKind.alert and not _alert_stored(db, ev):
                self._raise_alert(db, ev)
            if ev.mission_id is not None and ev.mission_state is not None:
                self._follow_mission(db, ev, ev.mission_id, MissionState(ev.mission_state))

    def _raise_alert(self, db: Session, ev: Event) -> None:
        alert = Alert(
            mower_id=ev.mower_id,
            mission_id=ev.mission_id,
            code=ev.code,
            message=ev.message,
            event_boot=ev.boot,
            event_seq=ev.seq,
        )
        db.add(alert)
        db.commit()
        live = LiveAlert(
            id=alert.id,
            mower_id=ev.mower_id,
            mission_id=ev.mission_id,
            code=ev.code,
            message=ev.message,
            at=alert.at.isoformat(),
        )
        self.state.publish_threadsafe(live, ev.mower_id)

    def _follow_mission(self, db: Session, ev: Event, mission_id: int, target: MissionState) -> None:
        mission = db.get(MissionRecord, mission_id)
        if mission is None or mission.mower_id != ev.mower_id:
            return
        by = f"mower:{ev.mower_id}"
        if mission.state == MissionState.pending.value and target in _PROVES_DISPATCH:
            # the mower has it, so it was dispatched (its acknowledgement was lost on the way)
            transition(db, mission, MissionState.dispatched, by, "the mower reports it has the mission")
        if can_transition(MissionState(mission.state), target):
            transition(db, mission, target, by, ev.message)
            if ev.progress is not None:
                mission.progress = ev.progress
            self.missions.finish_if_terminal(mission)
            if target in TERMINAL and is_way_back(db.get_one(PlanRecord, mission.plan_id)):
                # the way back's end is audited as the command that started it was
                result = "arrived" if target == MissionState.completed else target.value
                audit.record(
                    db, by, "mower.way_back", ev.mower_id, result, f"mission {mission_id}: {ev.message}"
                )
            db.commit()
            self.missions.publish(mission)

    # -- a mower's status -----------------------------------------------------------------------------
    async def reconcile(self, mower_id: str) -> None:
        """Brings missions in line with what the agent says it is doing (after a restart of either side)."""
        st = await self._status(mower_id)
        if st is None:
            return
        async with self.lock:
            await asyncio.to_thread(self.apply_status, mower_id, st)
        m = self.state.mowers.get(mower_id)
        if m is not None and heard_up_to(m, st.boot, st.last_telemetry_seq):
            await self.gaps.fill(mower_id)

    async def _status(self, mower_id: str) -> Status | None:
        link = self.state.link
        if link is None:
            return None
        try:
            replies = await asyncio.to_thread(
                link.query, keys.status(mower_id), b"{}", self.state.settings.command_timeout_s
            )
        except Exception:
            log.exception("status query to %s failed", mower_id)
            return None
        if not replies:
            return None
        try:
            return decode(Status, replies[0], MAX_EVENT_BYTES)
        except ProtocolError as exc:
            log.warning("status from %s refused: %s", mower_id, exc)
            return None

    def apply_status(self, mower_id: str, st: Status) -> None:
        self.profiles.store(mower_id, st)
        with self.state.sf() as db:
            open_missions = db.scalars(
                select(MissionRecord).where(
                    MissionRecord.mower_id == mower_id,
                    MissionRecord.state.in_(ON_MOWER),
                )
            ).all()
            for mission in open_missions:
                _settle(db, mission, mower_id, st)
                self.missions.finish_if_terminal(mission)
                db.commit()
                self.missions.publish(mission)


def _alert_stored(db: Session, ev: Event) -> bool:
    """An alert of this very event is stored already (applied by the mower's previous owner)."""
    found = db.scalar(
        select(Alert.id).where(
            Alert.mower_id == ev.mower_id, Alert.event_boot == ev.boot, Alert.event_seq == ev.seq
        )
    )
    return found is not None


def _settle(db: Session, mission: MissionRecord, mower_id: str, st: Status) -> None:
    """The mission takes the state its mower reports, or fails when the mower no longer has it."""
    if st.mission_id == mission.id and st.mission_state is not None:
        target = MissionState(st.mission_state)
        if target != MissionState(mission.state) and can_transition(MissionState(mission.state), target):
            transition(db, mission, target, "reconcile", f"mower {mower_id} reports {target.value}")
            mission.progress = st.progress
    elif st.mission_id != mission.id:
        transition(
            db,
            mission,
            MissionState.failed,
            "reconcile",
            f"mower {mower_id} no longer has this mission (it reports "
            f"{'mission ' + str(st.mission_id) if st.mission_id else 'none'})",
        )


def _mower_from_record(db: Session, m: MowerRecord) -> MowerLive:
    last = m.last_seq
    if m.boot is not None:
        # the snapshot may be older than the newest stored point
        stored = db.scalar(
            select(func.max(TrackPoint.seq)).where(
                TrackPoint.mower_id == m.id, TrackPoint.boot == m.boot, TrackPoint.seq > last
            )
        )
        last = max(last, stored if stored is not None else -1)
    live = MowerLive(id=m.id, approved=m.approved, boot=m.boot, seen_max=last, contiguous=last)
    if m.last_telemetry is not None:
        live.set_telemetry(json.dumps(m.last_telemetry), float(m.last_telemetry.get("t", 0.0)))
    return live
