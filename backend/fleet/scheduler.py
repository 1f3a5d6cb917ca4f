"""Runs schedules when due: on an approved, online, idle mower with enough battery, and says why not.

Every occurrence is claimed by inserting its row into schedule_runs, unique on (schedule, occurrence):
of two backends, or of a backend and itself after a restart, only one gets the row. An occurrence no
mower could take waits (status ``waiting``, with the reason) and is tried again at each check until its
deadline, each retry claimed by a compare-and-set on the status; past the deadline it is ``missed``.
A run interrupted while starting (the backend stopped) stays ``starting`` and is never started a second
time; past its deadline it is marked ``failed``, saying so.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any, Protocol

from sqlalchemy import CursorResult, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from backend.db.models import (
    FieldRecord,
    MissionRecord,
    MowerRecord,
    PlanRecord,
    ScheduleRecord,
    ScheduleRun,
    VehicleProfileRecord,
)
from backend.fields.frames import frame_of, to_local_geometry
from backend.fleet import fit
from backend.fleet.missions import new_mission
from backend.fleet.plan_records import plan_record
from backend.fleet.schedule_times import Occurrence, Timing, due
from backend.planning import PlanningError
from backend.planning.requests import AUTO, plan_request, request_params
from protocol.vehicle import VehicleProfile

log = logging.getLogger("mowfleet.scheduler")

OPEN_STATES = ("pending", "dispatched", "running", "paused")
SCHEDULER_USER = "scheduler"


class MowerStates(Protocol):
    """What the scheduler asks of the fleet (FleetService has it)."""

    def is_online(self, mower_id: str) -> bool: ...
    def telemetry_of(self, mower_id: str) -> dict[str, Any] | None: ...
    async def dispatch(self, mission_id: int, user: str) -> None: ...


def utc_now() -> datetime:
    return datetime.now(UTC)


def battery_of(telemetry: dict[str, Any] | None) -> float | None:
    if not telemetry:
        return None
    power = telemetry.get("power") or {}
    value = power.get("battery_pct")
    return None if value is None else float(value)


@dataclass(frozen=True)
class Choice:
    plan_id: int | None = None
    mower_id: str | None = None
    reason: str = ""
    final: bool = False  # the reason will not go away by waiting (the run fails)


class Scheduler:
    def __init__(
        self,
        session_factory: sessionmaker[Session],
        fleet: MowerStates,
        clock: Callable[[], datetime] = utc_now,
        check_s: float = 15.0,
    ) -> None:
        self.sf = session_factory
        self.fleet = fleet
        self.clock = clock
        self.check_s = check_s
        self._task: asyncio.Task | None = None

    # -- life cycle --------------------------------------------------------------------------------------
    def start(self) -> None:
        self._task = asyncio.create_task(self._loop(), name="scheduler")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._task
            self._task = None

    async def _loop(self) -> None:
        while True:
            try:
                await self.tick()
            except Exception:
                log.exception("schedule check failed")
            await asyncio.sleep(self.check_s)

    # -- one check ---------------------------------------------------------------------------------------
    async def tick(self) -> list[int]:
        """Closes occurrences past their deadline, then starts what is due; returns the runs it tried."""
        now = self.clock()
        claimed = await asyncio.to_thread(self._claim_due, now)
        for run_id, schedule_id, occ in claimed:
            await self._start(run_id, schedule_id, occ, now)
        return [run_id for run_id, _, _ in claimed]

    def _claim_due(self, now: datetime) -> list[tuple[int, int, Occurrence]]:
        with self.sf() as db:
            for run in db.scalars(
                select(ScheduleRun).where(ScheduleRun.status == "waiting", ScheduleRun.deadline <= now)
            ):
                run.status = "missed"
                run.reason = f"not started by its deadline: {run.reason}"
            for run in db.scalars(
                select(ScheduleRun).where(ScheduleRun.status == "starting", ScheduleRun.deadline <= now)
            ):
                made = f" (mission {run.mission_id} was made)" if run.mission_id is not None else ""
                run.status = "failed"
                run.reason = (
                    f"interrupted while it was being started{made}, as when the backend stopped; "
                    "it is not started twice"
                )
            db.commit()
            schedules = list(db.scalars(select(ScheduleRecord).where(ScheduleRecord.enabled)))
            claimed = []
            for s in schedules:
                occ = due(Timing.of(s), now)
                if occ is not None and (run_id := self._claim(db, s.id, occ)) is not None:
                    claimed.append((run_id, s.id, occ))
            return claimed

    @staticmethod
    def _claim(db: Session, schedule_id: int, occ: Occurrence) -> int | None:
        """The run's id if this backend now owns the occurrence (a new row, or a waiting one taken over)."""
        run = ScheduleRun(
            schedule_id=schedule_id, occurrence=occ.at, deadline=occ.deadline, status="starting"
        )
        db.add(run)
        try:
            db.commit()
            return run.id
        except IntegrityError:
            db.rollback()
        mine = (
            ScheduleRun.schedule_id == schedule_id,
            ScheduleRun.occurrence == occ.at,
        )
        claimed = db.execute(
            update(ScheduleRun).where(*mine, ScheduleRun.status == "waiting").values(status="starting")
        )
        assert isinstance(claimed, CursorResult)  # what an UPDATE statement returns
        taken = claimed.rowcount
        db.commit()
        return db.scalar(select(ScheduleRun.id).where(*mine)) if taken == 1 else None

    async def _start(self, run_id: int, schedule_id: int, occ: Occurrence, now: datetime) -> None:
        try:
            choice = await asyncio.to_thread(self._choose, schedule_id, occ, now)
        except Exception as exc:
            log.exception("schedule %s: choosing a mower failed", schedule_id)
            choice = Choice(reason=f"could not be started: {exc}", final=True)
        if choice.mower_id is None or choice.plan_id is None:  # a mower is chosen only with its plan
            await asyncio.to_thread(
                self._finish, run_id, "failed" if choice.final else "waiting", choice.reason
            )
            return
        mission_id = await asyncio.to_thread(
            self._create_mission, schedule_id, choice.plan_id, choice.mower_id
        )
        try:
            await self.fleet.dispatch(mission_id, SCHEDULER_USER)
        except Exception as exc:
            reason = getattr(exc, "message", None) or str(exc)
            await asyncio.to_thread(
                self._finish,
                run_id,
                "failed",
                f"mission {mission_id} on {choice.mower_id} was not started: {reason}",
                mission_id,
                choice.mower_id,
            )
            return
        await asyncio.to_thread(
            self._finish,
            run_id,
            "started",
            f"mission {mission_id} started on {choice.mower_id}",
            mission_id,
            choice.mower_id,
        )

    def _finish(
        self,
        run_id: int,
        status: str,
        reason: str,
        mission_id: int | None = None,
        mower_id: str | None = None,
    ) -> None:
        with self.sf() as db:
            run = db.get_one(ScheduleRun, run_id)
            run.status, run.reason = status, reason[:2000]
            run.mission_id, run.mower_id = mission_id, mower_id
            db.commit()

    def _create_mission(self, schedule_id: int, plan_id: int, mower_id: str) -> int:
        with self.sf() as db:
            m = new_mission(db, plan_id, mower_id, SCHEDULER_USER, f"created by schedule {schedule_id}")
            db.commit()
            return m.id

    # -- which mower, which plan -------------------------------------------------------------------------
    def _choose(self, schedule_id: int, occ: Occurrence, now: datetime) -> Choice:
        with self.sf() as db:
            s = db.get_one(ScheduleRecord, schedule_id)
            ready, not_ready = self._ready_mowers(db, s.min_battery_pct)
            wanted = f"no approved idle mower with ≥ {s.min_battery_pct:g} % battery"
            if not ready:
                return Choice(reason=f"{wanted}{_because(not_ready)}")
            plan = db.get(PlanRecord, s.plan_id) if s.plan_id is not None else None
            if plan is None:
                try:
                    plan = self._plan_for_profile(db, s)
                except PlanningError as exc:
                    return Choice(reason=f"cannot plan field {s.field_id}: {exc}", final=True)
            late = _too_late(plan, occ, now)
            if late:
                return Choice(plan_id=plan.id, reason=late)
            refused = []
            for mower in ready:
                reasons = fit.mower_refusals(db, plan, mower)
                if not reasons:
                    return Choice(plan_id=plan.id, mower_id=mower.id)
                refused.append(f"{mower.id} cannot drive plan {plan.id} ({'; '.join(reasons)})")
            return Choice(plan_id=plan.id, reason=f"{wanted} that can drive the plan{_because(refused)}")

    def _ready_mowers(self, db: Session, min_battery: float) -> tuple[list[MowerRecord], list[str]]:
        busy = dict(
            db.execute(
                select(MissionRecord.mower_id, MissionRecord.id).where(MissionRecord.state.in_(OPEN_STATES))
            ).all()
        )
        ready, why = [], []
        for mower in db.scalars(select(MowerRecord).where(MowerRecord.approved).order_by(MowerRecord.id)):
            battery = battery_of(self.fleet.telemetry_of(mower.id))
            if not self.fleet.is_online(mower.id):
                why.append(f"{mower.id} is offline")
            elif mower.id in busy:
                why.append(f"{mower.id} is on mission {busy[mower.id]}")
            elif battery is None:
                why.append(f"{mower.id} has not reported its battery")
            elif battery < min_battery:
                why.append(f"{mower.id} has {battery:.0f} % battery")
            else:
                ready.append(mower)
        if not why and not ready:
            why.append("no mower is approved")
        return ready, why

    def _plan_for_profile(self, db: Session, s: ScheduleRecord) -> PlanRecord:
        """A plan of the field for the schedule's vehicle profile: the one an earlier run made, while
        neither the field nor the profile changed since; else a new one."""
        field = db.get_one(FieldRecord, s.field_id)
        profile = db.get_one(VehicleProfileRecord, s.vehicle_profile_id)
        earlier = db.scalar(
            select(PlanRecord)
            .join(MissionRecord, MissionRecord.plan_id == PlanRecord.id)
            .join(ScheduleRun, ScheduleRun.mission_id == MissionRecord.id)
            .where(ScheduleRun.schedule_id == s.id, PlanRecord.field_id == field.id)
            .order_by(PlanRecord.id.desc())
            .limit(1)
        )
        if earlier is not None and earlier.created_at >= max(field.updated_at, profile.updated_at):
            return earlier
        vehicle = VehicleProfile.model_validate(profile.profile)
        params = request_params(vehicle, pattern=AUTO)
        local = to_local_geometry(field.geometry, frame_of(field.origin_lon, field.origin_lat))
        plan = plan_request(local, params)
        requested = {"vehicle_profile_id": profile.id, "pattern": AUTO, "schedule_id": s.id}
        record = plan_record(field.id, requested, params, vehicle, plan, SCHEDULER_USER)
        db.add(record)
        db.commit()
        return record


def _because(reasons: list[str]) -> str:
    return f": {'; '.join(reasons)}" if reasons else ""


def _too_late(plan: PlanRecord, occ: Occurrence, now: datetime) -> str:
    """Why the plan cannot start now and end inside the window, if it cannot."""
    est = (plan.stats or {}).get("est_duration_s")
    if occ.not_after is None or est is None:
        return ""
    if now + timedelta(seconds=float(est)) <= occ.deadline:
        return ""
    return f"the plan takes about {float(est) / 3600:.1f} h: started now it would not end by {occ.not_after}"
