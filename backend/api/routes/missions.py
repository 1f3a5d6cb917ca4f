"""Missions: create, dispatch, pause, resume, abort; state, track and coverage."""

from __future__ import annotations

import asyncio
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from typing import Annotated, Any

from anyio.to_thread import run_sync
from fastapi import APIRouter, Depends, HTTPException, Query, Request, Response, status
from shapely.geometry.base import BaseGeometry
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.deps import DB, Operator, Viewer, get_fleet, in_session
from backend.api.schemas import MissionIn, MissionOut, TransitionOut
from backend.db.models import (
    Alert,
    FieldRecord,
    MissionRecord,
    MissionTransition,
    MowerRecord,
    PlanRecord,
)
from backend.fields.formats import placemarks_kml
from backend.fleet import fit, report, track_export
from backend.fleet.missions import new_mission
from backend.fleet.service import FleetService
from backend.fleet.way_back import is_way_back
from protocol.messages import CommandName, MissionState
from protocol.plan_format import PlanCollection

router = APIRouter(prefix="/missions", tags=["missions"])
Fleet = Annotated[FleetService, Depends(get_fleet)]


def _get(db, mission_id: int) -> MissionRecord:
    m = db.get(MissionRecord, mission_id)
    if m is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission with id {mission_id}")
    return m


def mission_out(
    db, m: MissionRecord, fleet: FleetService | None, with_transitions: bool = True
) -> MissionOut:
    plan = db.get(PlanRecord, m.plan_id)
    field = db.get(FieldRecord, plan.field_id)
    live = fleet.live_coverage(m.id) if fleet else None
    covered = live if live is not None else m.covered_fraction
    missed = plan.stats.get("predicted_missed_fraction")
    end = m.ended_at or (m.updated_at if m.started_at else None)
    transitions = []
    if with_transitions:
        rows = db.scalars(
            select(MissionTransition)
            .where(MissionTransition.mission_id == m.id)
            .order_by(MissionTransition.id)
        )
        transitions = [
            TransitionOut(at=t.at, from_state=t.from_state, to_state=t.to_state, by=t.by, reason=t.reason)
            for t in rows
        ]
    return MissionOut(
        id=m.id,
        plan_id=m.plan_id,
        field_id=plan.field_id,
        mower_id=m.mower_id,
        state=MissionState(m.state),
        reason=m.reason,
        progress=m.progress,
        covered_fraction=covered,
        predicted_covered_fraction=None if missed is None else 1.0 - float(missed),
        created_by=m.created_by,
        created_at=m.created_at,
        updated_at=m.updated_at,
        started_at=m.started_at,
        ended_at=m.ended_at,
        duration_s=(end - m.started_at).total_seconds() if m.started_at and end else None,
        mowed_area_m2=covered * field.area_m2,
        purpose="way_back" if is_way_back(plan) else "mow",
        way_back_to=plan.params.get("to") if is_way_back(plan) else None,
        field_area_m2=field.area_m2,
        transitions=transitions,
    )


@router.post("", response_model=MissionOut, status_code=201)
def create_mission(body: MissionIn, db: DB, fleet: Fleet, user: Operator) -> MissionOut:
    plan = db.get(PlanRecord, body.plan_id)
    if plan is None:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"plan_id: no plan with id {body.plan_id}")
    mower = db.get(MowerRecord, body.mower_id)
    if mower is None:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"mower_id: no mower {body.mower_id!r}")
    if not mower.approved:
        raise HTTPException(
            status.HTTP_409_CONFLICT, f"mower {body.mower_id} is unregistered; an admin must approve it first"
        )
    reasons = fit.mower_refusals(db, plan, mower)
    if reasons:
        raise HTTPException(
            status.HTTP_409_CONFLICT, f"mower {mower.id} cannot drive plan {plan.id}: {'; '.join(reasons)}"
        )
    m = new_mission(db, body.plan_id, mower.id, user.username)
    db.commit()
    return mission_out(db, m, fleet)


def _utc(value: datetime | None) -> datetime | None:
    """A date from the query in UTC; one without a zone is taken as UTC."""
    if value is None:
        return None
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


@router.get("", response_model=list[MissionOut])
async def list_missions(
    request: Request,
    fleet: Fleet,
    _user: Viewer,
    mower_id: str | None = None,
    state: str | None = None,
    field_id: int | None = None,
    since: Annotated[datetime | None, Query(description="ISO 8601; missions created at or after it")] = None,
    until: Annotated[datetime | None, Query(description="ISO 8601; missions created before it")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
) -> list[MissionOut]:
    since, until = _utc(since), _utc(until)
    if since is not None and until is not None and since >= until:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            f"since ({since.isoformat()}) must be before until ({until.isoformat()})",
        )
    q = select(MissionRecord).order_by(MissionRecord.id.desc()).limit(limit)
    if mower_id:
        q = q.where(MissionRecord.mower_id == mower_id)
    if state:
        q = q.where(MissionRecord.state == state)
    if field_id is not None:
        q = q.join(PlanRecord, PlanRecord.id == MissionRecord.plan_id).where(PlanRecord.field_id == field_id)
    if since is not None:
        q = q.where(MissionRecord.created_at >= since)
    if until is not None:
        q = q.where(MissionRecord.created_at < until)

    def read(db: Session) -> list[MissionOut]:
        if field_id is not None and db.get(FieldRecord, field_id) is None:
            raise HTTPException(
                status.HTTP_422_UNPROCESSABLE_CONTENT, f"field_id: no field with id {field_id}"
            )
        if mower_id and db.get(MowerRecord, mower_id) is None:
            raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"mower_id: no mower {mower_id!r}")
        return [mission_out(db, m, fleet, with_transitions=False) for m in db.scalars(q)]

    return await in_session(request, read)


@router.get("/{mission_id}", response_model=MissionOut)
async def read_mission(request: Request, mission_id: int, fleet: Fleet, _user: Viewer) -> MissionOut:
    return await in_session(request, lambda db: mission_out(db, _get(db, mission_id), fleet))


async def _act(mission_id: int, action: str, db, fleet: FleetService, user) -> MissionOut:
    """A mission action; the database is used off the event loop (which ingest and the live map share)."""
    await run_sync(_get, db, mission_id)
    if action == "dispatch":  # a FleetError is answered as backend/api/errors.py says
        await fleet.dispatch(mission_id, user.username)
    else:
        await fleet.mission_command(mission_id, CommandName(action), user.username)

    def reread() -> MissionOut:
        db.expire_all()
        return mission_out(db, _get(db, mission_id), fleet)

    return await run_sync(reread)


@router.post("/{mission_id}/dispatch", response_model=MissionOut)
async def dispatch(mission_id: int, db: DB, fleet: Fleet, user: Operator) -> MissionOut:
    return await _act(mission_id, "dispatch", db, fleet, user)


@router.post("/{mission_id}/pause", response_model=MissionOut)
async def pause(mission_id: int, db: DB, fleet: Fleet, user: Operator) -> MissionOut:
    return await _act(mission_id, "pause", db, fleet, user)


@router.post("/{mission_id}/resume", response_model=MissionOut)
async def resume(mission_id: int, db: DB, fleet: Fleet, user: Operator) -> MissionOut:
    return await _act(mission_id, "resume", db, fleet, user)


@router.post("/{mission_id}/abort", response_model=MissionOut)
async def abort(mission_id: int, db: DB, fleet: Fleet, user: Operator) -> MissionOut:
    return await _act(mission_id, "abort", db, fleet, user)


KML_MEDIA = "application/vnd.google-earth.kml+xml"
ExportFormat = Annotated[str, Query(pattern="^(geojson|kml)$", description="geojson (default) or kml")]


def _kml(mission_id: int, what: str, placemarks: Sequence[tuple[str, Mapping[str, Any]]]) -> Response:
    return Response(
        placemarks_kml(f"Mission {mission_id} {what}", placemarks),
        media_type=KML_MEDIA,
        headers={"Content-Disposition": f'attachment; filename="mission-{mission_id}-{what}.kml"'},
    )


@router.get("/{mission_id}/track", response_model=None)
async def track(
    mission_id: int, db: DB, fleet: Fleet, _user: Viewer, format: ExportFormat = "geojson"
) -> PlanCollection | Response:
    """The track as driven, in the plan format: runs split where cutting or direction changes."""
    await run_sync(_get, db, mission_id)
    await fleet.flush()  # what has been received is in the answer
    fc = await run_sync(lambda: track_export.track_collection(track_export.track_rows(db, mission_id)))
    if format == "kml":
        return _kml(
            mission_id,
            "track",
            [(track_export.run_name(f, i), f["geometry"]) for i, f in enumerate(fc["features"])],
        )
    return fc


async def _coverage(
    mission_id: int, db, fleet: FleetService
) -> tuple[MissionRecord, track_export.MissionTrack, BaseGeometry]:
    """The mission, its field and stored track, and the mowed area (local frame)."""
    m = await run_sync(_get, db, mission_id)
    await fleet.flush()
    # database work off the event loop, so ingest and the live map go on meanwhile
    track = await run_sync(track_export.load_track, db, m)
    # the union of the footprint is CPU work: off the event loop too
    mowed = await asyncio.to_thread(track_export.mowed_area, track)
    return m, track, mowed


CoveragePart = Annotated[
    str,
    Query(
        pattern="^(mowed|missed)$",
        description="mowed (default): the swept cutter footprint; "
        "missed: the field (its holes left out) minus what was mowed",
    ),
]


@router.get("/{mission_id}/coverage", response_model=None)
async def coverage(
    mission_id: int,
    db: DB,
    fleet: Fleet,
    _user: Viewer,
    format: ExportFormat = "geojson",
    part: CoveragePart = "mowed",
) -> dict | Response:
    """The mowed area (the swept cutter footprint), or what of the field it missed, as a GeoJSON Feature
    in WGS84."""
    m, track, mowed = await _coverage(mission_id, db, fleet)
    shape = (
        mowed
        if part == "mowed"
        else await asyncio.to_thread(track_export.missed_area, track.local_field, mowed)
    )
    if format == "kml":
        title = f"Mowed by mission {m.id}" if part == "mowed" else f"Missed by mission {m.id}"
        geometry = track_export.wgs84_geometry(shape, track.frame)
        return _kml(mission_id, "coverage" if part == "mowed" else "missed", [(title, geometry)])
    live = fleet.live_coverage(m.id)
    covered = live if live is not None else m.covered_fraction
    return track_export.coverage_feature(m.id, part, covered, track, mowed, shape)


@router.get("/{mission_id}/report", response_model=None)
async def mission_report(
    mission_id: int,
    db: DB,
    fleet: Fleet,
    _user: Viewer,
    format: Annotated[str, Query(pattern="^(json|csv)$", description="json (default) or csv")] = "json",
) -> dict | Response:
    """Time and distance mowing and not, the stops and their reasons, area mowed, missed and per hour."""
    m, track, mowed = await _coverage(mission_id, db, fleet)

    def load():
        transitions = list(
            db.scalars(
                select(MissionTransition)
                .where(MissionTransition.mission_id == m.id)
                .order_by(MissionTransition.id)
            )
        )
        alerts = list(db.scalars(select(Alert).where(Alert.mission_id == m.id).order_by(Alert.at, Alert.id)))
        return transitions, alerts

    transitions, alerts = await run_sync(load)
    figures = await asyncio.to_thread(report.track_figures, track.rows, track.frame)
    out = report.build_report(
        m,
        track.field.name,
        track.field.area_m2,
        mowed.area,
        figures,
        report.stops_of(transitions, alerts),
        alerts,
        report.energy_of(track.rows),
    )
    if format == "csv":
        return Response(
            report.report_csv(out),
            media_type="text/csv",
            headers={"Content-Disposition": f'attachment; filename="mission-{m.id}-report.csv"'},
        )
    return out
