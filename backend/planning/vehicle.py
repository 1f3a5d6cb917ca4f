"""The planner's parameters for a vehicle profile (:class:`protocol.vehicle.VehicleProfile`)."""

from __future__ import annotations

import math
from typing import Any

from backend.planning.clothoid import SHIFT_SPEED_MPS, sharpness_for
from backend.planning.types import PlanParams
from protocol.vehicle import VehicleProfile


def plan_params(vehicle: VehicleProfile, **options: Any) -> PlanParams:
    """Its deck, its radius at the rear axle, its cutter offset, its body outline, its speeds and how
    fast its steering lets the S-shifts' curvature change."""
    return PlanParams(
        cut_width_m=vehicle.cut_width_m,
        min_turn_radius_m=vehicle.min_turn_radius_m,
        reference_offset_m=vehicle.cutter_offset_m,
        footprint=tuple(map(tuple, vehicle.outline().tolist())),
        speed_mps=vehicle.max_speed_mps,
        reverse_speed_mps=vehicle.max_reverse_speed_mps,
        turn_speed_mps=min(1.0, vehicle.max_speed_mps),
        shift_sharpness=sharpness_for(
            vehicle.wheelbase_m, math.radians(vehicle.steer_rate_deg_s), SHIFT_SPEED_MPS
        ),
        **options,
    )
