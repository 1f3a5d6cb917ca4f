"""Fleet plans (one field split among several mowers) and the fleet missions that carry them out.

POST /fields/{id}/fleet-plans, GET /fields/{id}/fleet-plans, GET /fleet-plans/{id};
POST /fleet-missions, GET /fleet-missions/{id}, POST /fleet-missions/{id}/dispatch|pause|resume|abort
(all missions, or one with ``?mower_id=``); GET /fleet-missions[?field_id=] lists them, newest first.
"""

from __future__ import annotations

import asyncio
import math
from typing import Annotated, Any, cast

import numpy as np
import shapely
from anyio.to_thread import run_sync
from fastapi import APIRouter, Depends, HTTPException, Query, Request, status
from shapely.geometry import MultiPolygon, Polygon
from sqlalchemy import select

from backend import audit
from backend.api.deps import DB, Operator, Viewer, get_fleet
from backend.api.field_http import get_field
from backend.api.fleet_plan_schemas import (
    FleetMissionIn,
    FleetMissionListItemOut,
    FleetMissionListPartOut,
    FleetMissionOut,
    FleetMissionPartOut,
    FleetPlanIn,
    FleetPlanOut,
    FleetPlanPartOut,
    ReassignIn,
)
from backend.api.schemas import PlanIn
from backend.api.vehicle_http import plan_vehicle
from backend.db.models import (
    FleetMissionPart,
    FleetMissionRecord,
    FleetPlanPart,
    FleetPlanRecord,
    MissionRecord,
    MowerRecord,
    PlanRecord,
)
from backend.db.types import utcnow
from backend.fields.frames import frame_of, local_geojson, to_local_geometry
from backend.fleet import fit
from backend.fleet import fleet_missions as fm
from backend.fleet.errors import FleetError
from backend.fleet.fleet_handover import Handover, end_paused, hand_over
from backend.fleet.fleet_starts import wall_delay
from backend.fleet.missions import new_mission
from backend.fleet.plan_records import plan_record
from backend.fleet.service import FleetService
from backend.planning import PlanningError
from backend.planning.fleet_schedule import DEFAULT_SAFETY_DISTANCE_M
from backend.planning.fleet_split import Member, split_field
from backend.planning.requests import refuse_oversized, refuse_turns_that_cannot_fit
from backend.planning.vehicle import plan_params
from protocol.geo import LocalFrame
from protocol.messages import CommandName, MissionState
from protocol.mission_states import TERMINAL

router = APIRouter(tags=["fleet plans"])
Fleet = Annotated[FleetService, Depends(get_fleet)]


def _wgs84(geometry: dict[str, Any], frame: LocalFrame) -> dict[str, Any]:
    shape = shapely.geometry.shape(geometry)
    moved = shapely.transform(shape, lambda xy: np.asarray(frame.coords_to_wgs84(xy), dtype=float))
    return local_geojson(cast(Polygon | MultiPolygon, moved))


def fleet_plan_out(db, fp: FleetPlanRecord) -> FleetPlanOut:
    fld = get_field(db, fp.field_id)
    frame = frame_of(fld.origin_lon, fld.origin_lat)
    parts = []
    for part in fp.parts:
        start = part.region_local.get("start") or [0.0, 0.0]
        lon, lat = frame.to_wgs84(float(start[0]), float(start[1]))
        parts.append(
            FleetPlanPartOut(
                position=part.position,
                mower_id=part.mower_id,
                vehicle_profile_id=part.vehicle_profile_id,
                plan_id=part.plan_id,
                est_duration_s=part.est_duration_s,
                region=_wgs84(part.region_local["geometry"], frame),
                start=(float(lon), float(lat)),
                start_delay_s=part.start_delay_s,
            )
        )
    return FleetPlanOut(
        id=fp.id,
        field_id=fp.field_id,
        plans=parts,
        makespan_s=fp.makespan_s,
        predicted_missed_fraction=fp.predicted_missed_fraction,
        margin_m=float(fp.params["margin_m"]),
        cut_bearing_deg=float(fp.params["cut_bearing_deg"]),
        safety_distance_m=float(fp.params.get("safety_distance_m", DEFAULT_SAFETY_DISTANCE_M)),
        predicted_min_distance_m=fp.params.get("closest_approach_m"),
        predicted_closest_approach_m=fp.params.get("closest_approach_m"),
        created_by=fp.created_by,
        created_at=fp.created_at,
    )


def _position(request: Request, mower: MowerRecord, frame: LocalFrame) -> tuple[float, float] | None:
    """Where the mower stands (local metres), from its live telemetry or the last stored."""
    fleet = getattr(request.app.state, "fleet", None)
    live = fleet.telemetry_of(mower.id) if fleet is not None else None
    t = live if live is not None else mower.last_telemetry
    if not t or t.get("lon") is None or t.get("lat") is None:
        return None
    x, y = frame.to_local(float(t["lon"]), float(t["lat"]))
    return float(x), float(y)


@router.post("/fields/{field_id}/fleet-plans", response_model=FleetPlanOut, status_code=201)
async def create_fleet_plan(
    field_id: int, body: FleetPlanIn, request: Request, db: DB, user: Operator
) -> FleetPlanOut:
    def load():
        fld = get_field(db, field_id)
        frame = frame_of(fld.origin_lon, fld.origin_lat)
        local = to_local_geometry(fld.geometry, frame)
        fleet: list[tuple[str | None, int | None, Any, tuple[float, float] | None]] = []
        for mower_id in body.mower_ids or []:
            vehicle = plan_vehicle(db, PlanIn(mower_id=mower_id))
            mower = db.get_one(MowerRecord, mower_id)
            fleet.append((mower_id, None, vehicle, _position(request, mower, frame)))
        for profile_id in body.vehicle_profile_ids or []:
            fleet.append((None, profile_id, plan_vehicle(db, PlanIn(vehicle_profile_id=profile_id)), None))
        return fld, local, fleet

    fld, local, fleet = await run_sync(load)
    members = []
    for _mower_id, _profile_id, vehicle, position in fleet:
        params = plan_params(vehicle)
        try:
            refuse_oversized(local.area / len(fleet), params.cut_width_m)
            refuse_turns_that_cannot_fit(local, params.min_turn_radius_m)
        except PlanningError as exc:
            detail = f"cannot plan this field: {exc}"
            raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, detail) from exc
        members.append(Member(params, position))
    try:
        split = await asyncio.to_thread(
            split_field,
            local,
            members,
            margin_m=body.margin_m,
            cut_bearing_deg=body.cut_bearing_deg,
            safety_distance_m=body.safety_distance_m,
        )
    except PlanningError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"cannot split this field: {exc}") from exc

    def store() -> FleetPlanOut:
        fp = FleetPlanRecord(
            field_id=fld.id,
            params=body.model_dump(mode="json")
            | {
                "cut_bearing_deg": split.cut_bearing_deg,
                "closest_approach_m": (
                    split.closest_approach_m
                    if split.closest_approach_m is not None and math.isfinite(split.closest_approach_m)
                    else None
                ),
            },
            makespan_s=split.makespan_s,
            predicted_missed_fraction=split.predicted_missed_fraction,
            created_by=user.username,
        )
        db.add(fp)
        db.flush()
        for position, region in enumerate(split.regions):
            mower_id, profile_id, vehicle, _ = fleet[region.member]
            requested = {"mower_id": mower_id, "vehicle_profile_id": profile_id, "fleet_plan_id": fp.id}
            record = plan_record(
                fld.id, requested, members[region.member].params, vehicle, region.plan, user.username
            )
            db.add(record)
            db.flush()
            db.add(
                FleetPlanPart(
                    fleet_plan_id=fp.id,
                    position=position,
                    mower_id=mower_id,
                    vehicle_profile_id=profile_id,
                    plan_id=record.id,
                    est_duration_s=region.est_duration_s,
                    start_delay_s=split.start_delay_s(region),
                    region_local={
                        "geometry": local_geojson(cast(Polygon | MultiPolygon, region.region)),
                        "start": list(region.start),
                    },
                )
            )
        audit.record(db, user.username, "fleet_plan.create", f"fleet plan {fp.id}", detail=f"field {fld.id}")
        db.commit()
        db.refresh(fp)
        return fleet_plan_out(db, fp)

    return await run_sync(store)


@router.get("/fields/{field_id}/fleet-plans", response_model=list[FleetPlanOut])
def list_fleet_plans(field_id: int, db: DB, _user: Viewer) -> list[FleetPlanOut]:
    get_field(db, field_id)
    rows = db.scalars(
        select(FleetPlanRecord).where(FleetPlanRecord.field_id == field_id).order_by(FleetPlanRecord.id)
    )
    return [fleet_plan_out(db, fp) for fp in rows]


def _fleet_plan(db, fleet_plan_id: int) -> FleetPlanRecord:
    fp = db.get(FleetPlanRecord, fleet_plan_id)
    if fp is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no fleet plan with id {fleet_plan_id}")
    return fp


@router.get("/fleet-plans/{fleet_plan_id}", response_model=FleetPlanOut)
def read_fleet_plan(fleet_plan_id: int, db: DB, _user: Viewer) -> FleetPlanOut:
    return fleet_plan_out(db, _fleet_plan(db, fleet_plan_id))


def fleet_mission_out(db, record: FleetMissionRecord, errors: list[str] | None = None) -> FleetMissionOut:
    st = fm.status(db, record)
    handed_to = {m.takes_over_mission_id: m.mission.id for m in st.members if m.takes_over_mission_id}
    return FleetMissionOut(
        id=record.id,
        fleet_plan_id=record.fleet_plan_id,
        field_id=st.field.id,
        missions=[
            FleetMissionPartOut(
                id=m.mission.id,
                position=m.position,
                mower_id=m.mission.mower_id,
                plan_id=m.mission.plan_id,
                state=MissionState(m.mission.state),
                reason=m.mission.reason,
                progress=m.mission.progress,
                covered_fraction=st.each_covered.get(m.mission.id, 0.0),
                started_at=m.mission.started_at,
                ended_at=m.mission.ended_at,
                dispatch_at=m.dispatch_at,
                takes_over_mission_id=m.takes_over_mission_id,
                handed_over_to_mission_id=handed_to.get(m.mission.id),
            )
            for m in st.members
        ],
        covered_fraction=st.covered_fraction,
        predicted_covered_fraction=1.0 - st.fleet_plan.predicted_missed_fraction,
        makespan_s=st.makespan_s,
        predicted_makespan_s=st.fleet_plan.makespan_s,
        finished=st.finished,
        created_by=record.created_by,
        created_at=record.created_at,
        errors=errors or [],
    )


def _drivers(db, fp: FleetPlanRecord, body: FleetMissionIn) -> list[MowerRecord]:
    """The mower of each region, checked: known, approved, and able to drive its region's plan."""
    parts = list(fp.parts)
    if body.mower_ids is not None and len(body.mower_ids) != len(parts):
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            f"mower_ids: fleet plan {fp.id} has {len(parts)} regions; give one mower for each",
        )
    if body.mower_ids is None and any(p.mower_id is None for p in parts):
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            f"mower_ids: fleet plan {fp.id} was made for vehicle profiles; give the mower of each region",
        )
    ids = body.mower_ids if body.mower_ids is not None else [p.mower_id for p in parts]
    mowers = []
    for part, mower_id in zip(parts, ids, strict=True):
        mower = db.get(MowerRecord, mower_id)
        if mower is None:
            raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"mower_ids: no mower {mower_id!r}")
        if not mower.approved:
            raise HTTPException(
                status.HTTP_409_CONFLICT, f"mower {mower_id} is unregistered; an admin must approve it first"
            )
        reasons = fit.mower_refusals(db, db.get_one(PlanRecord, part.plan_id), mower)
        if reasons:
            raise HTTPException(
                status.HTTP_409_CONFLICT,
                f"mower {mower_id} cannot drive region {part.position + 1} (plan {part.plan_id}): "
                f"{'; '.join(reasons)}",
            )
        mowers.append(mower)
    return mowers


@router.post("/fleet-missions", response_model=FleetMissionOut, status_code=201)
async def create_fleet_mission(body: FleetMissionIn, db: DB, fleet: Fleet, user: Operator) -> FleetMissionOut:
    def create():
        fp = db.get(FleetPlanRecord, body.fleet_plan_id)
        if fp is None:
            raise HTTPException(
                status.HTTP_422_UNPROCESSABLE_CONTENT,
                f"fleet_plan_id: no fleet plan with id {body.fleet_plan_id}",
            )
        mowers = _drivers(db, fp, body)
        if body.dispatch:
            offline = [m.id for m in mowers if not fleet.is_online(m.id)]
            if offline:
                raise HTTPException(
                    status.HTTP_409_CONFLICT,
                    f"mower {', '.join(offline)} {'is' if len(offline) == 1 else 'are'} offline; "
                    "no mission was created",
                )
        record = FleetMissionRecord(fleet_plan_id=fp.id, created_by=user.username)
        db.add(record)
        db.flush()
        missions = []
        now = utcnow()
        for part, mower in zip(fp.parts, mowers, strict=True):
            m = new_mission(
                db,
                part.plan_id,
                mower.id,
                user.username,
                f"region {part.position + 1} of fleet mission {record.id}",
            )
            # a delayed start waits in the database (backend/fleet/fleet_starts.py dispatches it)
            waits = body.dispatch and part.start_delay_s > 0
            db.add(
                FleetMissionPart(
                    fleet_mission_id=record.id,
                    position=part.position,
                    mission_id=m.id,
                    dispatch_at=now + wall_delay(part.start_delay_s) if waits else None,
                )
            )
            if not waits:
                missions.append(m)
        audit.record(
            db,
            user.username,
            "fleet_mission.create",
            f"fleet mission {record.id}",
            detail=f"fleet plan {fp.id}",
        )
        db.commit()
        return record, missions

    record, missions = await run_sync(create)
    errors = await fm.act(fleet, missions, "dispatch", user.username) if body.dispatch else []
    return await _reread(db, fleet, record.id, errors)


def _fleet_mission(db, fleet_mission_id: int) -> FleetMissionRecord:
    record = db.get(FleetMissionRecord, fleet_mission_id)
    if record is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no fleet mission with id {fleet_mission_id}")
    return record


async def _reread(db, fleet: FleetService, fleet_mission_id: int, errors: list[str] | None = None):
    await fleet.flush()  # what the mowers sent is in the union coverage

    def load() -> FleetMissionOut:
        db.expire_all()
        return fleet_mission_out(db, _fleet_mission(db, fleet_mission_id), errors)

    return await run_sync(load)


@router.get("/fleet-missions/{fleet_mission_id}", response_model=FleetMissionOut)
async def read_fleet_mission(fleet_mission_id: int, db: DB, fleet: Fleet, _user: Viewer) -> FleetMissionOut:
    await run_sync(_fleet_mission, db, fleet_mission_id)
    return await _reread(db, fleet, fleet_mission_id)


@router.post("/fleet-missions/{fleet_mission_id}/reassign", response_model=FleetMissionOut)
async def reassign_fleet_mission(
    fleet_mission_id: int, body: ReassignIn, db: DB, fleet: Fleet, user: Operator
) -> FleetMissionOut:
    """Hands a stopped mower's unfinished part to another mower, which starts where the first stopped
    (backend/fleet/fleet_handover.py); 409 with the reason when either mower cannot."""
    await run_sync(_fleet_mission, db, fleet_mission_id)
    online = fleet.is_online(body.to_mower_id)

    def attempt(dry_run: bool) -> Handover:
        db.expire_all()
        return hand_over(
            db, fleet_mission_id, body.from_mower_id, body.to_mower_id, online, user.username, dry_run
        )

    check = await run_sync(attempt, True)
    errors: list[str] = []
    if check.from_state == MissionState.paused:
        try:  # the paused mower ends its mission (it must not resume over the other's work)
            await fleet.mission_command(check.from_mission_id, CommandName.abort, user.username)
        except FleetError as exc:
            errors.append(f"mission {check.from_mission_id}: {exc.message}; ended here")
            await run_sync(
                end_paused, db, check.from_mission_id, user.username, f"handed over ({exc.message})"
            )
    done = await run_sync(attempt, False)
    successor = await run_sync(db.get_one, MissionRecord, done.to_mission_id)
    errors += await fm.act(fleet, [successor], "dispatch", user.username)
    return await _reread(db, fleet, fleet_mission_id, errors)


MowerQuery = Annotated[
    str | None, Query(min_length=1, max_length=64, description="act on this mower's mission only")
]


async def _act(fleet_mission_id: int, action: str, mower_id: str | None, db, fleet: FleetService, user):
    def targets():
        record = _fleet_mission(db, fleet_mission_id)
        members = fm.members_of(db, record.id)
        if mower_id is not None:
            chosen = [m.mission for m in members if m.mission.mower_id == mower_id]
            if not chosen:
                raise HTTPException(
                    status.HTTP_422_UNPROCESSABLE_CONTENT,
                    f"mower_id: mower {mower_id!r} has no mission in fleet mission {fleet_mission_id}",
                )
            return chosen
        chosen = [m.mission for m in members if fm.applies(action, MissionState(m.mission.state))]
        if not chosen:
            raise HTTPException(
                status.HTTP_409_CONFLICT, f"no mission of fleet mission {fleet_mission_id} can {action} now"
            )
        return chosen

    chosen = await run_sync(targets)
    errors = await fm.act(fleet, chosen, action, user.username)
    if errors and len(errors) == len(chosen):
        raise HTTPException(status.HTTP_409_CONFLICT, "; ".join(errors))
    return await _reread(db, fleet, fleet_mission_id, errors)


def _action_route(action: str):
    async def route(
        fleet_mission_id: int, db: DB, fleet: Fleet, user: Operator, mower_id: MowerQuery = None
    ) -> FleetMissionOut:
        return await _act(fleet_mission_id, action, mower_id, db, fleet, user)

    return route


for _action in fm.ACTIONS:
    router.add_api_route(
        f"/fleet-missions/{{fleet_mission_id}}/{_action}",
        _action_route(_action),
        methods=["POST"],
        response_model=FleetMissionOut,
        name=f"fleet_mission_{_action}",
        summary=f"{_action.capitalize()} every mission of the fleet mission it applies to, or one mower's",
    )


@router.get("/fleet-missions", response_model=list[FleetMissionListItemOut])
def list_fleet_missions(
    db: DB,
    _user: Viewer,
    field_id: Annotated[int | None, Query(ge=1, le=2**31 - 1, description="of this field only")] = None,
    limit: Annotated[int, Query(ge=1, le=500, description="at most this many, the newest")] = 50,
) -> list[FleetMissionListItemOut]:
    """The fleet missions (of one field), newest first: what a screen opened later follows again."""
    if field_id is not None:
        get_field(db, field_id)
    query = select(FleetMissionRecord, FleetPlanRecord.field_id).join(
        FleetPlanRecord, FleetPlanRecord.id == FleetMissionRecord.fleet_plan_id
    )
    if field_id is not None:
        query = query.where(FleetPlanRecord.field_id == field_id)
    rows = db.execute(query.order_by(FleetMissionRecord.id.desc()).limit(limit)).all()
    listed = []
    for record, fld_id in rows:
        parts = [
            FleetMissionListPartOut(
                id=m.mission.id,
                position=m.position,
                mower_id=m.mission.mower_id,
                state=MissionState(m.mission.state),
            )
            for m in fm.members_of(db, record.id)
        ]
        listed.append(
            FleetMissionListItemOut(
                id=record.id,
                fleet_plan_id=record.fleet_plan_id,
                field_id=fld_id,
                missions=parts,
                finished=all(p.state in TERMINAL for p in parts),
                created_by=record.created_by,
                created_at=record.created_at,
            )
        )
    return listed
