"""Sending a standing mower back to the start of its mission or to a home point.

The operator's ``return_to_start`` and ``return_home`` commands are not passed on to the mower: the backend
asks the mower where it stands (its status: cutter position, heading, e-stop, mission), plans the way inside
the field (:mod:`backend.planning.way_back`, where the reasons for planning it here are given), stores it as
a plan of the field with ``params.purpose = "way_back"`` and sends it as a mission of its own over the usual
mission path. The mower drives it with its tracking controller under its whole safety envelope, the cutter
off, and ends it standing at the target: that mission's state and transitions say how it went (the last one:
how far from the target it stopped), and the audit log has the command, the mission and its end.

Where it goes:

- ``return_to_start``: the first point of the mower's last mowing mission, facing along its first pass;
- ``return_home``: the ``point`` given with the command (lon, lat), else the home the mower announces in its
  status (``mower-agent run --home``); the mower ends with its rear axle (where its antenna is, and where an
  idle mower's position is reported) on it, in whichever heading has the shortest way. The way is planned
  in the field of the mower's last mission if that holds both ends, else in a stored field that does.

A mower on a running mission is refused (pause it first); a paused mission is aborted before the mower
leaves, as the operator is told in the command's answer (dispatch it again to mow the field).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any

from shapely.geometry import Point
from shapely.geometry.base import BaseGeometry
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import audit
from backend.db.models import FieldRecord, MissionRecord, MowerRecord, PlanRecord
from backend.fields.frames import frame_of, to_local_geometry
from backend.fleet.errors import Conflict, NoAnswer, NotFound, Refused
from backend.fleet.live_state import FleetState
from backend.fleet.missions import new_mission
from backend.planning.turns import Pose
from backend.planning.types import PlanningError
from backend.planning.vehicle import plan_params
from backend.planning.way_back import plan_way_back
from protocol import keys
from protocol.geo import LocalFrame
from protocol.messages import MAX_EVENT_BYTES, CommandName, MissionState, ProtocolError, Reply, Status, decode
from protocol.vehicle import DEFAULT_PROFILE, VehicleProfile

PURPOSE = "way_back"
TARGETS = ("start", "home")


def is_way_back(plan: PlanRecord) -> bool:
    return bool(plan.params.get("purpose") == PURPOSE)


@dataclass
class Trip:
    """What the way back is planned in and to."""

    field: FieldRecord
    frame: LocalFrame
    local: BaseGeometry
    target: tuple[float, float]  # local metres
    heading: float | None  # the body's yaw at the target, if one is wanted
    behind: float  # how far behind the cutter the target is (0: the cutter; home: the rear axle)
    label: str  # "the start of mission 12", "home"
    paused_mission: int | None


class WayBack:
    """The way back for one mower at a time, from the command to the dispatched mission."""

    def __init__(
        self,
        state: FleetState,
        dispatch: Callable[[int, str], Awaitable[None]],
        abort: Callable[[int, str], Awaitable[None]],
    ) -> None:
        self.state = state
        self._dispatch = dispatch
        self._abort = abort

    async def send(self, mower_id: str, target: str, user: str, point: tuple[float, float] | None) -> Reply:
        """Plans the way back and dispatches it (audited either way); FleetError when it cannot be done."""
        action = f"command.{CommandName.return_to_start.value if target == 'start' else 'return_home'}"
        try:
            reply = await self._send(mower_id, target, user, point)
        except (Conflict, Refused, NoAnswer, NotFound) as exc:
            await asyncio.to_thread(self._audit, user, action, mower_id, "refused", exc.message)
            raise
        await asyncio.to_thread(self._audit, user, action, mower_id, "accepted", reply.reason)
        return reply

    async def _send(self, mower_id: str, target: str, user: str, point: tuple[float, float] | None) -> Reply:
        self.state.require_commandable(mower_id)
        st = await self._status(mower_id)
        start = _standing(st)
        trip = await asyncio.to_thread(self._trip, mower_id, target, st, point)
        vehicle = await asyncio.to_thread(self._vehicle, mower_id, st)
        pose = Pose(*trip.frame.to_local(*start[:2]), start[2])
        params = plan_params(vehicle)
        try:
            way = await asyncio.to_thread(
                plan_way_back, trip.local, params, pose, trip.target, trip.heading, trip.behind
            )
        except PlanningError as exc:
            raise Refused(f"no way back to {trip.label}: {exc}") from None
        if trip.paused_mission is not None:
            await self._abort(trip.paused_mission, user)
        mission_id = await asyncio.to_thread(self._store, mower_id, trip, way.plan, vehicle, user)
        await self._dispatch(mission_id, user)
        lon, lat = trip.frame.to_wgs84(*trip.target)
        ended = f" (paused mission {trip.paused_mission} aborted)" if trip.paused_mission else ""
        return Reply(
            accepted=True,
            reason=f"driving back to {trip.label}: {way.length_m:.1f} m, mission {mission_id}{ended}",
            data={
                "mission_id": mission_id,
                "target": [lon, lat],
                "length_m": round(way.length_m, 2),
                "planning_seconds": way.planning_seconds,
            },
        )

    async def _status(self, mower_id: str) -> Status:
        answers = await asyncio.to_thread(
            self.state.running_link().query,
            keys.status(mower_id),
            b"{}",
            self.state.settings.command_timeout_s,
        )
        if not answers:
            raise NoAnswer(f"mower {mower_id} did not say where it stands in time")
        try:
            return decode(Status, answers[0], MAX_EVENT_BYTES)
        except ProtocolError as exc:
            raise Refused(f"mower {mower_id} answered unreadably: {exc}") from None

    def _trip(self, mower_id: str, target: str, st: Status, point: tuple[float, float] | None) -> Trip:
        with self.state.sf() as db:
            last = _last_mowing_mission(db, mower_id)
            paused = _paused_mission(db, mower_id, st)
            if target == "start":
                if last is None:
                    raise Conflict(f"mower {mower_id} has had no mission whose start it could return to")
                plan = db.get_one(PlanRecord, last.plan_id)
                fld = db.get_one(FieldRecord, plan.field_id)
                frame = frame_of(fld.origin_lon, fld.origin_lat)
                first = plan.geojson_local["features"][0]
                (x0, y0), (x1, y1) = first["geometry"]["coordinates"][:2]
                heading = math.atan2(y1 - y0, x1 - x0)
                if (first.get("properties") or {}).get("direction") == "reverse":
                    heading += math.pi
                local = to_local_geometry(fld.geometry, frame)
                db.expunge(fld)
                label = f"the start of mission {last.id}"
                return Trip(fld, frame, local, (x0, y0), heading, 0.0, label, paused)
            home = point or st.home
            if home is None:
                raise Conflict(
                    f"mower {mower_id} has no home point: give one with the command (point: [lon, lat]) or "
                    "start the mower with --home LON,LAT"
                )
            found = _field_holding(db, last, st.cutter or home, home)
            if found is None:
                raise Conflict(
                    f"the home point {home[0]:.6f}, {home[1]:.6f} and the mower are not in one field; a way "
                    "back is planned inside a field only"
                )
            db.expunge(found[0])
            at = found[1].to_local(*home)
            return Trip(found[0], found[1], found[2], at, None, self._offset(mower_id, st), "home", paused)

    def _offset(self, mower_id: str, st: Status) -> float:
        """The home is where the mower waits: its antenna, at the rear axle, the cutter ahead of it."""
        return self._vehicle(mower_id, st).cutter_offset_m

    def _vehicle(self, mower_id: str, st: Status) -> VehicleProfile:
        if st.vehicle is not None:
            return st.vehicle
        with self.state.sf() as db:
            record = db.get(MowerRecord, mower_id)
            made = record.vehicle if record is not None else None
        return VehicleProfile.model_validate(made) if made else DEFAULT_PROFILE

    def _store(self, mower_id: str, trip: Trip, plan: Any, vehicle: VehicleProfile, user: str) -> int:
        """The way as a plan of the field and a pending mission of it (committed together)."""
        lon, lat = trip.frame.to_wgs84(*trip.target)
        with self.state.sf() as db:
            record = PlanRecord(
                field_id=trip.field.id,
                params={
                    "purpose": PURPOSE,
                    "to": trip.label,
                    "target": [lon, lat],
                    "cut_width_m": vehicle.cut_width_m,
                    "min_turn_radius_m": vehicle.min_turn_radius_m,
                    "reference_offset_m": vehicle.cutter_offset_m,
                    "speed_mps": min(1.0, vehicle.max_speed_mps),
                    "vehicle": vehicle.api(),
                },
                stats=plan["stats"],
                geojson_local=plan,
                created_by=user,
            )
            db.add(record)
            db.flush()
            mission = new_mission(db, record.id, mower_id, user, why=f"way back to {trip.label}")
            db.commit()
            return mission.id

    def _audit(self, user: str, action: str, target: str, result: str, detail: str) -> None:
        with self.state.sf() as db:
            audit.record(db, user, action, target, result, detail)
            db.commit()


def _standing(st: Status) -> tuple[float, float, float]:
    """Where the mower's cutter stands and its body's yaw, or why it cannot be sent back now."""
    if st.estop:
        raise Conflict(f"mower {st.mower_id} is emergency-stopped; reset the stop first")
    if st.mission_state in (MissionState.running, MissionState.dispatched):
        raise Conflict(
            f"mower {st.mower_id} is on mission {st.mission_id} ({st.mission_state.value}); pause it first"
        )
    if st.recording:
        raise Conflict(f"mower {st.mower_id} is recording a boundary; stop the recording first")
    if st.moving:
        raise Conflict(f"mower {st.mower_id} is moving; let it stand first")
    if st.cutter is None or st.heading_deg is None:
        raise Conflict(f"mower {st.mower_id} has no RTK-fixed position and heading to plan the way from")
    return st.cutter[0], st.cutter[1], math.radians(90.0 - st.heading_deg)


def _last_mowing_mission(db: Session, mower_id: str) -> MissionRecord | None:
    rows = db.execute(
        select(MissionRecord, PlanRecord)
        .join(PlanRecord, PlanRecord.id == MissionRecord.plan_id)
        .where(MissionRecord.mower_id == mower_id)
        .order_by(MissionRecord.id.desc())
        .limit(50)
    ).all()
    return next((mission for mission, plan in rows if not is_way_back(plan)), None)


def _paused_mission(db: Session, mower_id: str, st: Status) -> int | None:
    """The paused mission on the mower, which is aborted before the way back is sent."""
    if st.mission_state != MissionState.paused or st.mission_id is None:
        return None
    mission = db.get(MissionRecord, st.mission_id)
    if mission is None or mission.mower_id != mower_id or mission.state != MissionState.paused.value:
        return None
    return mission.id


def _field_holding(
    db: Session, last: MissionRecord | None, here: tuple[float, float], there: tuple[float, float]
) -> tuple[FieldRecord, LocalFrame, BaseGeometry] | None:
    """The last mission's field if it holds both points, else the first stored field that does."""
    fields = list(db.scalars(select(FieldRecord).order_by(FieldRecord.id)))
    if last is not None:
        plan = db.get_one(PlanRecord, last.plan_id)
        fields.sort(key=lambda f: f.id != plan.field_id)
    for fld in fields:
        frame = frame_of(fld.origin_lon, fld.origin_lat)
        local = to_local_geometry(fld.geometry, frame)
        if all(local.contains(Point(frame.to_local(*p))) for p in (here, there)):
            return fld, frame, local
    return None
