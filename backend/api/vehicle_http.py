"""The vehicle a plan is asked for, in the API's terms, for every router that plans (a field's plans, a
fleet plan's regions): a mower's announced profile or a named one, 422 for one that does not exist and 409 for
a mower that has not announced its profile yet."""

from __future__ import annotations

from fastapi import HTTPException, status
from sqlalchemy.orm import Session

from backend.api.schemas import PlanIn
from backend.db.models import MowerRecord, VehicleProfileRecord
from protocol.vehicle import VehicleProfile


def plan_vehicle(db: Session, body: PlanIn) -> VehicleProfile | None:
    """The profile a plan is asked for: a mower's announced one or a named one; None for numbers."""
    if body.mower_id is not None:
        mower = db.get(MowerRecord, body.mower_id)
        if mower is None:
            raise HTTPException(
                status.HTTP_422_UNPROCESSABLE_CONTENT, f"mower_id: no mower {body.mower_id!r}"
            )
        if mower.vehicle is None:
            raise HTTPException(
                status.HTTP_409_CONFLICT,
                f"mower {body.mower_id} has not announced its vehicle profile yet (it does when it comes "
                "online); plan for a vehicle_profile_id or with explicit numbers",
            )
        return VehicleProfile.model_validate(mower.vehicle)
    if body.vehicle_profile_id is not None:
        record = db.get(VehicleProfileRecord, body.vehicle_profile_id)
        if record is None:
            raise HTTPException(
                status.HTTP_422_UNPROCESSABLE_CONTENT,
                f"vehicle_profile_id: no vehicle profile with id {body.vehicle_profile_id}",
            )
        return VehicleProfile.model_validate(record.profile)
    return None
