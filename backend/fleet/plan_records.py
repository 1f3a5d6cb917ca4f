"""A computed plan as the database keeps it: the parameters it was asked for and made with."""

from __future__ import annotations

from typing import Any

from backend.db.models import PlanRecord
from backend.planning import PlanParams
from protocol.vehicle import VehicleProfile


def plan_record(
    field_id: int,
    requested: dict[str, Any],
    params: PlanParams,
    vehicle: VehicleProfile | None,
    plan,
    user: str,
) -> PlanRecord:
    recorded = requested | {
        "cut_width_m": params.cut_width_m,
        "min_turn_radius_m": params.min_turn_radius_m,
        "reference_offset_m": params.reference_offset_m,
        "speed_mps": params.speed_mps,
        "vehicle": vehicle.api() if vehicle is not None else None,
    }
    return PlanRecord(
        field_id=field_id,
        params=recorded,
        stats=plan.stats,
        geojson_local=plan.to_feature_collection(),
        created_by=user,
    )
