"""Coverage plans of a field: POST /fields/{id}/plans, GET /fields/{id}/plans, GET /plans/{id}."""

from __future__ import annotations

import asyncio
from typing import Any

from anyio.to_thread import run_sync
from fastapi import APIRouter, HTTPException, status
from sqlalchemy import select

from backend import audit
from backend.api.deps import DB, Operator, Viewer
from backend.api.field_http import get_field
from backend.api.schemas import PlanFitOut, PlanIn, PlanOut
from backend.api.vehicle_http import plan_vehicle
from backend.db.models import MowerRecord, PlanRecord
from backend.fields.frames import frame_of, to_local_geometry
from backend.fleet import fit
from backend.fleet.plan_records import plan_record
from backend.fleet.way_back import is_way_back
from backend.planning import PlanningError
from backend.planning.requests import auto_or, plan_request, request_params
from backend.planning.types import stats_in
from protocol.plan_format import reprojected

router = APIRouter(tags=["plans"])


def plan_out(p: PlanRecord, to_wgs84) -> PlanOut:
    geojson = reprojected(p.geojson_local, to_wgs84)
    stats = stats_in(p.stats or {}, to_wgs84)
    return PlanOut(
        id=p.id,
        field_id=p.field_id,
        params=p.params,
        stats=stats,
        geojson=dict(geojson),
        created_at=p.created_at,
    )


def _wgs84_converter(field):
    frame = frame_of(field.origin_lon, field.origin_lat)
    return lambda coords: [list(c) for c in frame.coords_to_wgs84(coords)]


@router.post("/fields/{field_id}/plans", response_model=PlanOut, status_code=201)
async def create_plan(field_id: int, body: PlanIn, db: DB, user: Operator) -> PlanOut:
    # the database off the event loop (a slow one must not stall ingest and the live map), the planner
    # on a thread of its own (it may take long, and is no API thread's work)
    def load():
        field = get_field(db, field_id)
        local = to_local_geometry(field.geometry, frame_of(field.origin_lon, field.origin_lat))
        return field, local, plan_vehicle(db, body)

    field, local, vehicle = await run_sync(load)
    options: dict[str, Any] = {
        "pattern": body.pattern,
        "headland_passes": auto_or(body.headland_passes, int, "headland_passes"),
        "angle_deg": auto_or(body.angle_deg, float, "angle_deg"),
    }
    # without a mower or a profile, PlanIn holds both numbers (its validator refuses one alone)
    params = request_params(vehicle, body.cut_width_m, body.min_turn_radius_m, **options)
    try:
        plan = await asyncio.to_thread(plan_request, local, params)
    except PlanningError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"cannot plan this field: {exc}") from exc
    record = plan_record(field.id, body.model_dump(mode="json"), params, vehicle, plan, user.username)

    def store() -> PlanOut:
        db.add(record)
        db.flush()
        audit.record(db, user.username, "plan.create", f"plan {record.id}", detail=f"field {field.id}")
        db.commit()
        return plan_out(record, _wgs84_converter(field))

    return await run_sync(store)


@router.get("/fields/{field_id}/plans", response_model=list[PlanOut])
def list_plans(field_id: int, db: DB, _user: Viewer) -> list[PlanOut]:
    field = get_field(db, field_id)
    conv = _wgs84_converter(field)
    rows = db.scalars(select(PlanRecord).where(PlanRecord.field_id == field_id).order_by(PlanRecord.id))
    # the ways back to a start or a home are plans of the field too, but not ones to mow it with
    return [plan_out(p, conv) for p in rows if not is_way_back(p)]


@router.get("/plans/{plan_id}/mowers", response_model=list[PlanFitOut])
def plan_mowers(plan_id: int, db: DB, _user: Viewer) -> list[PlanFitOut]:
    """Which approved mowers can drive this plan, and why the others cannot."""
    p = db.get(PlanRecord, plan_id)
    if p is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no plan with id {plan_id}")
    mowers = db.scalars(select(MowerRecord).where(MowerRecord.approved).order_by(MowerRecord.id))
    out = []
    for m in mowers:
        reasons = fit.mower_refusals(db, p, m)
        out.append(
            PlanFitOut(
                mower_id=m.id, can_drive=not reasons, reasons=reasons, vehicle_known=m.vehicle is not None
            )
        )
    return out


@router.get("/plans/{plan_id}", response_model=PlanOut)
def read_plan(plan_id: int, db: DB, _user: Viewer) -> PlanOut:
    p = db.get(PlanRecord, plan_id)
    if p is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no plan with id {plan_id}")
    return plan_out(p, _wgs84_converter(p.field))
