"""Dispatch and commands: a mission order sent to its mower, commands to a mower or its mission, each
acknowledged by the agent and audited. Callers hold the service's lock for dispatch and mission commands,
so they never interleave with applying the agents' events."""

from __future__ import annotations

import asyncio
import uuid
from typing import Any, cast

from sqlalchemy.orm import Session

from backend import audit
from backend.db.models import FieldRecord, MissionRecord, MowerRecord, PlanRecord
from backend.fields.frames import frame_of, local_geojson, to_local_geometry
from backend.fleet.active_missions import ActiveMissions
from backend.fleet.errors import BadAnswer, Conflict, NoAnswer, NotFound, Refused
from backend.fleet.live_state import FleetState
from backend.fleet.missions import TransitionError, can_transition, transition
from protocol import keys
from protocol.messages import (
    MAX_EVENT_BYTES,
    Command,
    CommandName,
    MissionOrder,
    MissionState,
    ProtocolError,
    Reply,
    decode,
    encode,
    plan_hash,
)
from protocol.plan_format import PlanCollection
from protocol.vehicle import VehicleProfile

MAX_REPLY_BYTES = 16 * 1024 * 1024  # a command's reply may carry data (a recorded boundary)

# the mission state each mission command leads to
MISSION_TARGETS = {
    CommandName.pause: MissionState.paused,
    CommandName.resume: MissionState.running,
    CommandName.abort: MissionState.aborted,
}


class Dispatcher:
    def __init__(self, state: FleetState, missions: ActiveMissions) -> None:
        self.state = state
        self.missions = missions

    # -- dispatch -------------------------------------------------------------------------------------
    async def dispatch(self, mission_id: int, user: str) -> None:
        """Sends a pending mission to its mower; dispatched when it accepts, failed otherwise."""
        mower_id, payload = await asyncio.to_thread(self._prepare, mission_id)
        self._require_ready(mower_id)
        reply = await self._send_order(mower_id, payload)
        reason = self._refusal(mower_id, reply)
        await asyncio.to_thread(self._record_dispatch, mission_id, user, reason)
        if reply is None:
            raise NoAnswer(reason)
        if reason:
            raise Refused(reason)

    def _prepare(self, mission_id: int) -> tuple[str, bytes]:
        with self.state.sf() as db:
            mission = db.get(MissionRecord, mission_id)
            if mission is None:
                raise NotFound(f"no mission with id {mission_id}")
            if mission.state != MissionState.pending.value:
                raise Conflict(f"mission {mission_id} is {mission.state}; only a pending one is dispatched")
            return mission.mower_id, encode(_order(db, mission))

    def _require_ready(self, mower_id: str) -> None:
        m = self.state.mowers.get(mower_id)
        if m is None or not m.approved:
            raise Conflict(f"mower {mower_id} is not approved; an admin must approve it first")
        if not self.state.is_online(mower_id):
            raise Conflict(f"mower {mower_id} is offline")
        self.state.running_link()

    async def _send_order(self, mower_id: str, payload: bytes) -> Reply | None:
        """The mower's reply to the order, asked up to dispatch_attempts times; None when it never answers."""
        s = self.state.settings
        for _attempt in range(s.dispatch_attempts):
            answers = await asyncio.to_thread(
                self.state.running_link().query, keys.mission(mower_id), payload, s.dispatch_timeout_s
            )
            if answers:
                try:
                    return decode(Reply, answers[0], MAX_EVENT_BYTES)
                except ProtocolError as exc:
                    return Reply(accepted=False, reason=f"unreadable reply ({exc})")
        return None

    def _refusal(self, mower_id: str, reply: Reply | None) -> str:
        """Why the mission was not dispatched ("" when the mower accepted it)."""
        s = self.state.settings
        if reply is None:
            return (
                f"mower {mower_id} did not acknowledge the mission after {s.dispatch_attempts} attempts "
                f"({s.dispatch_attempts * s.dispatch_timeout_s:g} s)"
            )
        if not reply.accepted:
            return f"rejected by mower {mower_id}: {reply.reason}"
        return ""

    def _record_dispatch(self, mission_id: int, user: str, reason: str) -> None:
        with self.state.sf() as db:
            mission = db.get_one(MissionRecord, mission_id)
            target = MissionState.dispatched if not reason else MissionState.failed
            transition(db, mission, target, user, reason or "accepted by the mower")
            result = "ok" if not reason else "failed"
            audit.record(db, user, "mission.dispatch", f"mission {mission_id}", result, reason)
            if not reason:
                self.missions.activate(db, mission)
            db.commit()
            self.missions.publish(mission)

    # -- commands -------------------------------------------------------------------------------------
    async def command(
        self, mower_id: str, name: CommandName, user: str, mission_id: int | None = None, **params: Any
    ) -> Reply:
        """Sends a command and waits for the agent's acknowledgement (audited either way)."""
        action = f"command.{name.value}"
        m = self.state.mowers.get(mower_id)
        if m is None:
            raise NotFound(f"no mower {mower_id}")
        if not m.approved:
            raise Conflict(f"mower {mower_id} is not approved")
        if not self.state.is_online(mower_id):
            await asyncio.to_thread(self._audit, user, action, mower_id, "refused", "offline")
            raise Conflict(f"mower {mower_id} is offline; the command was not sent")
        cmd = Command(
            command=name, command_id=uuid.uuid4().hex, issued_by=user, mission_id=mission_id, **params
        )
        answers = await asyncio.to_thread(
            self.state.running_link().query,
            keys.cmd(mower_id),
            encode(cmd),
            self.state.settings.command_timeout_s,
        )
        if not answers:
            await asyncio.to_thread(self._audit, user, action, mower_id, "timeout", "")
            raise NoAnswer(f"mower {mower_id} did not acknowledge {name.value} in time")
        try:
            reply = decode(Reply, answers[0], MAX_REPLY_BYTES)
        except ProtocolError as exc:
            raise BadAnswer(f"mower {mower_id} answered unreadably: {exc}") from exc
        result = "accepted" if reply.accepted else "rejected"
        await asyncio.to_thread(self._audit, user, action, mower_id, result, reply.reason)
        return reply

    async def mission_command(self, mission_id: int, name: CommandName, user: str) -> None:
        """Pauses, resumes or aborts a mission through its mower (a pending one is aborted here)."""
        mower_id, state = await asyncio.to_thread(self._load_for_command, mission_id, name)
        if name == CommandName.abort and state == MissionState.pending.value:
            await asyncio.to_thread(
                self._set_state, mission_id, MissionState.aborted, user, "aborted before dispatch"
            )
            return
        reply = await self.command(mower_id, name, user, mission_id=mission_id)
        if not reply.accepted:
            raise Refused(f"mower {mower_id} refused to {name.value}: {reply.reason}")
        target = MISSION_TARGETS[name]
        await asyncio.to_thread(self._set_state, mission_id, target, user, f"{name.value} by {user}")

    def _load_for_command(self, mission_id: int, name: CommandName) -> tuple[str, str]:
        with self.state.sf() as db:
            mission = db.get(MissionRecord, mission_id)
            if mission is None:
                raise NotFound(f"no mission with id {mission_id}")
            target = MISSION_TARGETS[name]
            # resuming a running mission clears what halted the mower (a lost link, leaving the field)
            halted_running = name == CommandName.resume and mission.state == MissionState.running.value
            if not halted_running and not can_transition(MissionState(mission.state), target):
                raise Conflict(f"mission {mission_id} is {mission.state}; it cannot {name.value}")
            return mission.mower_id, mission.state

    def _set_state(self, mission_id: int, target: MissionState, user: str, reason: str) -> None:
        with self.state.sf() as db:
            mission = db.get_one(MissionRecord, mission_id)
            try:
                transition(db, mission, target, user, reason)
            except TransitionError:
                return  # the agent's own event got there first
            self.missions.finish_if_terminal(mission)
            audit.record(db, user, f"mission.{target.value}", f"mission {mission_id}")
            db.commit()
            self.missions.publish(mission)

    def _audit(self, user: str, action: str, target: str, result: str, detail: str) -> None:
        with self.state.sf() as db:
            audit.record(db, user, action, target, result, detail)
            db.commit()


def _order(db: Session, mission: MissionRecord) -> MissionOrder:
    plan = db.get_one(PlanRecord, mission.plan_id)
    fld = db.get_one(FieldRecord, plan.field_id)
    frame = frame_of(fld.origin_lon, fld.origin_lat)
    local = to_local_geometry(fld.geometry, frame)
    return MissionOrder(
        mission_id=mission.id,
        origin=(fld.origin_lon, fld.origin_lat),
        field=local_geojson(local),
        # the stored plan was written from a PlanCollection (plan_records); MissionOrder validates it
        plan=cast(PlanCollection, plan.geojson_local),
        cut_width_m=float(plan.params["cut_width_m"]),
        min_turn_radius_m=float(plan.params["min_turn_radius_m"]),
        speed_mps=float(plan.params.get("speed_mps", 1.5)),
        start_segment=mission.start_segment or 0,
        plan_hash=plan_hash(plan.geojson_local),
        vehicle=_checked_vehicle(db, mission, plan),
    )


def _checked_vehicle(db: Session, mission: MissionRecord, plan: PlanRecord) -> VehicleProfile | None:
    """The vehicle the plan was checked for: the mower's announced one (a mission is created only when its
    body fits the plan), else the one the plan was made for."""
    mower = db.get(MowerRecord, mission.mower_id)
    made = mower.vehicle if mower is not None and mower.vehicle else plan.params.get("vehicle")
    return VehicleProfile.model_validate(made) if made else None
