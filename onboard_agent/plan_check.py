"""The mower's own check of a mission's plan against its profile, whatever the backend checked before."""

from __future__ import annotations

import math

from protocol.messages import MissionOrder
from protocol.vehicle import VehicleProfile


def plan_refusals(vehicle: VehicleProfile, order: MissionOrder) -> list[str]:
    """The mower's own check of a plan (whatever the backend checked): its deck, its turns, and the body
    the plan was checked for, which must hold this mower's body."""
    stats = order.plan.get("stats") or {}
    planned = stats.get("planned_turn_radius_m")
    if not isinstance(planned, int | float):
        planned = math.hypot(order.min_turn_radius_m, vehicle.cutter_offset_m)
    out = vehicle.refusals(order.cut_width_m, float(planned))
    if order.vehicle is not None and not (
        order.vehicle.body().buffer(1e-6).contains(vehicle.body())
        and abs(order.vehicle.cutter_offset_m - vehicle.cutter_offset_m) < 1e-6
    ):
        out.append("the plan was checked for another body outline or cutter offset than this mower's")
    return out
