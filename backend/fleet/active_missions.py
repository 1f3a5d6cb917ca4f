"""Missions on a mower: their live coverage raster from start (or restart) to a terminal state, and the
live messages that tell clients of each transition."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import FieldRecord, MissionRecord, PlanRecord, TrackPoint
from backend.fields.frames import frame_of, to_local_geometry
from backend.fleet.coverage import CoverageGrid
from backend.fleet.live_state import ActiveMission, FleetState
from backend.fleet.missions import TERMINAL
from protocol.live import LiveMission
from protocol.messages import MissionState


class ActiveMissions:
    def __init__(self, state: FleetState) -> None:
        self.state = state

    def activate(self, db: Session, mission: MissionRecord) -> ActiveMission:
        """The mission is on its mower: its coverage grows with telemetry, from what is stored already."""
        plan = db.get_one(PlanRecord, mission.plan_id)
        fld = db.get_one(FieldRecord, plan.field_id)
        local = to_local_geometry(fld.geometry, frame_of(fld.origin_lon, fld.origin_lat))
        grid = CoverageGrid(local, float(plan.params["cut_width_m"]))
        _replay_coverage(db, mission.id, grid)
        am = ActiveMission(mission.id, mission.mower_id, grid, mission.progress, mission.segment)
        self.state.active[mission.id] = am
        return am

    def finish_if_terminal(self, mission: MissionRecord) -> None:
        """A mission that ended keeps its final coverage (and a completed one its whole progress)."""
        if MissionState(mission.state) in TERMINAL:
            am = self.state.active.pop(mission.id, None)
            if am is not None:
                mission.covered_fraction = am.coverage.fraction
                if mission.state == MissionState.completed.value:
                    mission.progress = 1.0

    def publish(self, mission: MissionRecord) -> None:
        """The mission's state to live clients (callers may run on worker threads)."""
        am = self.state.active.get(mission.id)
        msg = LiveMission(
            mission_id=mission.id,
            mower_id=mission.mower_id,
            state=MissionState(mission.state),
            reason=mission.reason,
            progress=mission.progress,
            covered_fraction=am.coverage.fraction if am else mission.covered_fraction,
        )
        self.state.publish_threadsafe(msg, mission.mower_id)

    def coverage(self, mission_id: int) -> float | None:
        am = self.state.active.get(mission_id)
        return am.coverage.fraction if am else None


def _replay_coverage(db: Session, mission_id: int, grid: CoverageGrid) -> None:
    rows = db.execute(
        select(TrackPoint.x, TrackPoint.y, TrackPoint.cutting)
        .where(TrackPoint.mission_id == mission_id)
        .order_by(TrackPoint.boot, TrackPoint.seq)
    )
    for x, y, cutting in rows:
        if cutting and x is not None and y is not None:
            grid.add(x, y)
        else:
            grid.lift()
