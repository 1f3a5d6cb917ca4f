"""Mowers: the fleet with live state; approval (admin); commands; boundary recording."""

from __future__ import annotations

from typing import Annotated

from anyio.to_thread import run_sync
from fastapi import APIRouter, Depends, HTTPException, Request, status
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import audit
from backend.api.deps import DB, Admin, Operator, Viewer, get_fleet, in_session
from backend.api.field_http import field_out, validated
from backend.api.schemas import BoundaryStopIn, CommandOut, FieldOut, MowerCommandIn, MowerCreate, MowerOut
from backend.db.models import MissionRecord, MowerRecord
from backend.fields import store
from backend.fields.formats import boundary_from_track
from backend.fields.validation import GeometryError
from backend.fleet.service import FleetService
from protocol.messages import CommandName
from protocol.mission_states import ON_MOWER

router = APIRouter(prefix="/mowers", tags=["mowers"])
Fleet = Annotated[FleetService, Depends(get_fleet)]
RETURNS = {"return_to_start": "start", "return_home": "home"}  # the way-back commands and their target


def mower_out(db, m: MowerRecord, fleet: FleetService | None) -> MowerOut:
    mission_id = db.scalar(
        select(MissionRecord.id)
        .where(MissionRecord.mower_id == m.id, MissionRecord.state.in_(ON_MOWER))
        .order_by(MissionRecord.id.desc())
        .limit(1)
    )
    live = fleet.telemetry_of(m.id) if fleet else None
    return MowerOut(
        id=m.id,
        name=m.name,
        online=bool(fleet and fleet.is_online(m.id)),
        approved=m.approved,
        last_seen=m.last_seen,
        telemetry=live if live is not None else m.last_telemetry,
        mission_id=mission_id,
        vehicle=m.vehicle,
        home=fleet.home_of(m.id) if fleet else None,
    )


def _get(db, mower_id: str) -> MowerRecord:
    m = db.get(MowerRecord, mower_id)
    if m is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mower {mower_id!r}")
    return m


@router.get("", response_model=list[MowerOut])
async def list_mowers(request: Request, fleet: Fleet, _user: Viewer) -> list[MowerOut]:
    def read(db: Session) -> list[MowerOut]:
        return [mower_out(db, m, fleet) for m in db.scalars(select(MowerRecord).order_by(MowerRecord.id))]

    return await in_session(request, read)


@router.get("/{mower_id}", response_model=MowerOut)
async def read_mower(request: Request, mower_id: str, fleet: Fleet, _user: Viewer) -> MowerOut:
    return await in_session(request, lambda db: mower_out(db, _get(db, mower_id), fleet))


@router.post("", response_model=MowerOut, status_code=201)
def register_mower(body: MowerCreate, db: DB, fleet: Fleet, admin: Admin) -> MowerOut:
    if db.get(MowerRecord, body.id) is not None:
        raise HTTPException(status.HTTP_409_CONFLICT, f"mower {body.id!r} is already registered")
    m = MowerRecord(id=body.id, name=body.name or body.id, approved=body.approved)
    db.add(m)
    audit.record(db, admin.username, "mower.register", body.id, detail=f"approved={body.approved}")
    db.commit()
    fleet.set_approved(m.id, m.approved)
    return mower_out(db, m, fleet)


@router.post("/{mower_id}/approve", response_model=MowerOut)
def approve_mower(mower_id: str, db: DB, fleet: Fleet, admin: Admin) -> MowerOut:
    m = _get(db, mower_id)
    m.approved = True
    audit.record(db, admin.username, "mower.approve", mower_id)
    db.commit()
    fleet.set_approved(mower_id, True)
    return mower_out(db, m, fleet)


@router.post("/{mower_id}/commands", response_model=CommandOut)
async def command_mower(
    mower_id: str, body: MowerCommandIn, db: DB, fleet: Fleet, user: Operator
) -> CommandOut:
    await run_sync(_get, db, mower_id)  # the database off the event loop (ingest and the live map run there)
    if body.command in RETURNS:  # planned here and sent as a mission (backend/fleet/way_back.py)
        reply = await fleet.return_to(mower_id, RETURNS[body.command], user.username, body.point)
        return CommandOut(accepted=True, reason=reply.reason, data=reply.data)
    params = body.model_dump(exclude={"command", "point"}, exclude_none=True)
    reply = await fleet.command(mower_id, CommandName(body.command), user.username, **params)
    if not reply.accepted:
        raise HTTPException(
            status.HTTP_409_CONFLICT, f"mower {mower_id} refused {body.command}: {reply.reason}"
        )
    return CommandOut(accepted=True, reason=reply.reason, data=reply.data)


@router.post("/{mower_id}/record-boundary/stop", response_model=FieldOut, status_code=201)
async def stop_recording(
    mower_id: str, body: BoundaryStopIn, db: DB, fleet: Fleet, user: Operator
) -> FieldOut:
    """Stops boundary recording on the mower and makes a field of the loop it drove."""
    await run_sync(_get, db, mower_id)  # the database off the event loop (ingest and the live map run there)
    reply = await fleet.command(mower_id, CommandName.record_boundary_stop, user.username)
    if not reply.accepted:
        raise HTTPException(status.HTTP_409_CONFLICT, f"mower {mower_id} refused: {reply.reason}")
    points = [tuple(p) for p in reply.data.get("points", [])]

    def make_field() -> FieldOut:
        try:
            geometry = boundary_from_track(points)
        except GeometryError as exc:
            raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"recorded boundary: {exc}") from exc
        return field_out(store.create_field(db, user.username, body.name, validated(geometry)))

    return await run_sync(make_field)
