"""Fleet missions: one mission per region of a fleet plan, created together, dispatched and commanded
through the fleet service's own entry points, and watched as one: each mission's state, what all of
them mowed together, and the makespan so far. See docs/ARCHITECTURE.md (fleet plans and missions)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

import shapely
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import (
    FieldRecord,
    FleetMissionPart,
    FleetMissionRecord,
    FleetPlanRecord,
    MissionRecord,
    PlanRecord,
    TrackPoint,
)
from backend.db.types import utcnow
from backend.fields.frames import frame_of, to_local_geometry
from backend.fleet.coverage import footprint
from backend.fleet.errors import FleetError
from backend.fleet.missions import can_transition
from backend.fleet.service import FleetService
from protocol.messages import CommandName, MissionState
from protocol.mission_states import TERMINAL

ACTIONS = ("dispatch", "pause", "resume", "abort")
#: the state an action moves a mission to (dispatch: from pending only)
TARGETS = {
    "dispatch": MissionState.dispatched,
    "pause": MissionState.paused,
    "resume": MissionState.running,
    "abort": MissionState.aborted,
}


@dataclass
class Member:
    position: int
    mission: MissionRecord
    plan: PlanRecord
    dispatch_at: datetime | None = None  # a waiting mission is dispatched then
    takes_over_mission_id: int | None = None  # the stopped mission whose remainder this one mows


@dataclass
class FleetStatus:
    record: FleetMissionRecord
    fleet_plan: FleetPlanRecord
    field: FieldRecord
    members: list[Member]
    covered_fraction: float
    each_covered: dict[int, float]
    makespan_s: float | None

    @property
    def finished(self) -> bool:
        return all(MissionState(m.mission.state) in TERMINAL for m in self.members)


def members_of(db: Session, fleet_mission_id: int) -> list[Member]:
    rows = db.execute(
        select(FleetMissionPart, MissionRecord, PlanRecord)
        .join(MissionRecord, MissionRecord.id == FleetMissionPart.mission_id)
        .join(PlanRecord, PlanRecord.id == MissionRecord.plan_id)
        .where(FleetMissionPart.fleet_mission_id == fleet_mission_id)
        .order_by(FleetMissionPart.position, FleetMissionPart.id)
    ).all()
    return [
        Member(part.position, m, plan, part.dispatch_at, part.takes_over_mission_id) for part, m, plan in rows
    ]


def _mowed(db: Session, member: Member):
    """The ground this mission's cutter swept (local metres), from its stored track."""
    rows = db.execute(
        select(TrackPoint.x, TrackPoint.y, TrackPoint.cutting)
        .where(TrackPoint.mission_id == member.mission.id, TrackPoint.x.is_not(None))
        .order_by(TrackPoint.boot, TrackPoint.seq)
    ).all()
    if not rows:
        return shapely.Polygon()
    width = float(member.plan.params["cut_width_m"])
    return footprint([(r.x, r.y) for r in rows], [bool(r.cutting) for r in rows], width)


def _makespan(members: list[Member]) -> float | None:
    starts = [m.mission.started_at for m in members if m.mission.started_at is not None]
    if not starts:
        return None
    ends: list[datetime] = []
    for m in members:
        if MissionState(m.mission.state) not in TERMINAL:
            ends.append(utcnow())
        elif m.mission.ended_at is not None:
            ends.append(m.mission.ended_at)
    return (max(ends, default=min(starts)) - min(starts)).total_seconds()


def status(db: Session, record: FleetMissionRecord) -> FleetStatus:
    """Each mission, the union of what they mowed (share of the field) and the makespan so far."""
    fleet_plan = db.get_one(FleetPlanRecord, record.fleet_plan_id)
    fld = db.get_one(FieldRecord, fleet_plan.field_id)
    members = members_of(db, record.id)
    local = to_local_geometry(fld.geometry, frame_of(fld.origin_lon, fld.origin_lat))
    mowed = {m.mission.id: _mowed(db, m).intersection(local) for m in members}
    area = local.area or 1.0
    union = shapely.union_all(list(mowed.values())) if mowed else shapely.Polygon()
    return FleetStatus(
        record=record,
        fleet_plan=fleet_plan,
        field=fld,
        members=members,
        covered_fraction=min(1.0, float(union.area) / area),
        each_covered={k: min(1.0, float(v.area) / area) for k, v in mowed.items()},
        makespan_s=_makespan(members),
    )


def applies(action: str, state: MissionState) -> bool:
    """Whether ``action`` means anything for a mission in ``state`` (acting on all skips the rest)."""
    if action == "dispatch":
        return state == MissionState.pending
    if action == "resume" and state == MissionState.running:
        return True  # resuming a running mission clears what halted it
    return can_transition(state, TARGETS[action])


async def act(fleet: FleetService, missions: list[MissionRecord], action: str, user: str) -> list[str]:
    """``action`` on each mission through the fleet service; what failed, one line per mission (one
    mower's refusal does not keep the others from going on)."""
    errors = []
    for m in missions:
        try:
            if action == "dispatch":
                await fleet.dispatch(m.id, user)
            else:
                await fleet.mission_command(m.id, CommandName(action), user)
        except FleetError as exc:
            errors.append(f"mission {m.id} on {m.mower_id}: {exc.message}")
    return errors
