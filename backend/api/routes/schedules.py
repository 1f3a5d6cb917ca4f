"""Schedules: recurring missions; what each occurrence came to."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Response, status
from sqlalchemy import delete, select

from backend import audit
from backend.api.deps import DB, Operator, Viewer
from backend.api.schedule_schemas import ScheduleIn, ScheduleOut, ScheduleRunOut
from backend.db.models import FieldRecord, PlanRecord, ScheduleRecord, ScheduleRun, VehicleProfileRecord
from backend.db.types import utcnow
from backend.fleet.schedule_times import Timing, next_start

router = APIRouter(prefix="/schedules", tags=["schedules"])

RUNS_SHOWN = 20


def _get(db, schedule_id: int) -> ScheduleRecord:
    s = db.get(ScheduleRecord, schedule_id)
    if s is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no schedule with id {schedule_id}")
    return s


def _run_out(r: ScheduleRun) -> ScheduleRunOut:
    return ScheduleRunOut(
        occurrence=r.occurrence,
        deadline=r.deadline,
        status=r.status,
        reason=r.reason,
        mission_id=r.mission_id,
        mower_id=r.mower_id,
        updated_at=r.updated_at,
    )


def schedule_out(db, s: ScheduleRecord, runs_shown: int = 1) -> ScheduleOut:
    runs = db.scalars(
        select(ScheduleRun)
        .where(ScheduleRun.schedule_id == s.id)
        .order_by(ScheduleRun.occurrence.desc())
        .limit(runs_shown)
    ).all()
    shown = [_run_out(r) for r in runs]
    return ScheduleOut(
        id=s.id,
        name=s.name,
        field_id=s.field_id,
        plan_id=s.plan_id,
        vehicle_profile_id=s.vehicle_profile_id,
        days=list(s.days),
        start_time=s.start_time,
        not_before=s.not_before,
        not_after=s.not_after,
        timezone=s.timezone,
        min_battery_pct=s.min_battery_pct,
        enabled=s.enabled,
        created_by=s.created_by,
        created_at=s.created_at,
        updated_at=s.updated_at,
        next_start=next_start(Timing.of(s), utcnow()) if s.enabled else None,
        last_result=shown[0] if shown else None,
        runs=shown if runs_shown > 1 else [],
    )


def _check_refs(db, body: ScheduleIn) -> None:
    if db.get(FieldRecord, body.field_id) is None:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT, f"field_id: no field with id {body.field_id}"
        )
    if body.plan_id is not None:
        plan = db.get(PlanRecord, body.plan_id)
        if plan is None:
            raise HTTPException(
                status.HTTP_422_UNPROCESSABLE_CONTENT, f"plan_id: no plan with id {body.plan_id}"
            )
        if plan.field_id != body.field_id:
            raise HTTPException(
                status.HTTP_422_UNPROCESSABLE_CONTENT,
                f"plan_id: plan {plan.id} is of field {plan.field_id}, not of field {body.field_id}",
            )
    if body.vehicle_profile_id is not None and db.get(VehicleProfileRecord, body.vehicle_profile_id) is None:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            f"vehicle_profile_id: no vehicle profile with id {body.vehicle_profile_id}",
        )


def _describe(body: ScheduleIn) -> str:
    return f"{body.name}: {','.join(body.days)} at {body.start_time} {body.timezone}"


@router.get("", response_model=list[ScheduleOut])
def list_schedules(db: DB, _user: Viewer) -> list[ScheduleOut]:
    return [schedule_out(db, s) for s in db.scalars(select(ScheduleRecord).order_by(ScheduleRecord.id))]


@router.get("/{schedule_id}", response_model=ScheduleOut)
def read_schedule(schedule_id: int, db: DB, _user: Viewer) -> ScheduleOut:
    """The schedule with its newest runs (each occurrence: started, waiting, missed or failed, and why)."""
    return schedule_out(db, _get(db, schedule_id), RUNS_SHOWN)


@router.post("", response_model=ScheduleOut, status_code=201)
def create_schedule(body: ScheduleIn, db: DB, user: Operator) -> ScheduleOut:
    _check_refs(db, body)
    s = ScheduleRecord(**body.model_dump(), created_by=user.username)
    db.add(s)
    db.flush()
    audit.record(db, user.username, "schedule.create", f"schedule {s.id}", detail=_describe(body))
    db.commit()
    return schedule_out(db, s)


@router.put("/{schedule_id}", response_model=ScheduleOut)
def replace_schedule(schedule_id: int, body: ScheduleIn, db: DB, user: Operator) -> ScheduleOut:
    s = _get(db, schedule_id)
    _check_refs(db, body)
    for key, value in body.model_dump().items():
        setattr(s, key, value)
    s.updated_at = utcnow()
    audit.record(db, user.username, "schedule.update", f"schedule {s.id}", detail=_describe(body))
    db.commit()
    return schedule_out(db, s)


@router.delete("/{schedule_id}", status_code=204)
def delete_schedule(schedule_id: int, db: DB, user: Operator) -> Response:
    s = _get(db, schedule_id)
    db.execute(delete(ScheduleRun).where(ScheduleRun.schedule_id == schedule_id))
    db.delete(s)
    audit.record(db, user.username, "schedule.delete", f"schedule {schedule_id}", detail=s.name)
    db.commit()
    return Response(status_code=204)
