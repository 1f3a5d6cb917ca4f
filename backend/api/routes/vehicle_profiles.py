"""Named vehicle profiles kept by admins (for mowers not yet online, and for planning ahead)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Response, status
from sqlalchemy import func, select

from backend import audit
from backend.api.deps import DB, Admin, Viewer
from backend.api.schemas import VehicleProfileOut
from backend.db.models import VehicleProfileRecord
from protocol.vehicle import VehicleProfile

router = APIRouter(prefix="/vehicle-profiles", tags=["vehicle profiles"])


def profile_out(r: VehicleProfileRecord) -> VehicleProfileOut:
    return VehicleProfileOut(
        id=r.id,
        name=r.name,
        vehicle=r.profile,
        created_by=r.created_by,
        created_at=r.created_at,
        updated_at=r.updated_at,
    )


def get_profile(db, profile_id: int) -> VehicleProfileRecord:
    r = db.get(VehicleProfileRecord, profile_id)
    if r is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no vehicle profile with id {profile_id}")
    return r


def _refuse_taken(db, name: str, own_id: int | None = None) -> None:
    q = select(VehicleProfileRecord.id).where(func.lower(VehicleProfileRecord.name) == name.lower())
    other = db.scalar(q)
    if other is not None and other != own_id:
        raise HTTPException(status.HTTP_409_CONFLICT, f"a vehicle profile named {name!r} exists (id {other})")


@router.get("", response_model=list[VehicleProfileOut])
def list_profiles(db: DB, _user: Viewer) -> list[VehicleProfileOut]:
    return [
        profile_out(r) for r in db.scalars(select(VehicleProfileRecord).order_by(VehicleProfileRecord.id))
    ]


@router.get("/{profile_id}", response_model=VehicleProfileOut)
def read_profile(profile_id: int, db: DB, _user: Viewer) -> VehicleProfileOut:
    return profile_out(get_profile(db, profile_id))


@router.post("", response_model=VehicleProfileOut, status_code=201)
def create_profile(body: VehicleProfile, db: DB, admin: Admin) -> VehicleProfileOut:
    _refuse_taken(db, body.name)
    r = VehicleProfileRecord(name=body.name, profile=body.api(), created_by=admin.username)
    db.add(r)
    db.flush()
    audit.record(db, admin.username, "vehicle_profile.create", f"vehicle profile {r.id}", detail=body.name)
    db.commit()
    return profile_out(r)


@router.put("/{profile_id}", response_model=VehicleProfileOut)
def replace_profile(profile_id: int, body: VehicleProfile, db: DB, admin: Admin) -> VehicleProfileOut:
    r = get_profile(db, profile_id)
    _refuse_taken(db, body.name, profile_id)
    r.name, r.profile = body.name, body.api()
    audit.record(db, admin.username, "vehicle_profile.update", f"vehicle profile {r.id}", detail=body.name)
    db.commit()
    return profile_out(r)


@router.delete("/{profile_id}", status_code=204)
def delete_profile(profile_id: int, db: DB, admin: Admin) -> Response:
    r = get_profile(db, profile_id)
    db.delete(r)
    audit.record(db, admin.username, "vehicle_profile.delete", f"vehicle profile {profile_id}", detail=r.name)
    db.commit()
    return Response(status_code=204)
