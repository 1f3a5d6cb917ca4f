"""Which vehicle a plan is made for, and whether a mower can drive a plan: deck, turns and body.

A plan made for a profile records it (``params.vehicle``); a mower whose deck, turning radius or body
differ is checked against the plan itself: the same width within 5 cm, curves (at the cutter) no tighter
than its own cutter turns, and its body outline swept along the plan inside the field
(:mod:`backend.planning.footprint`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from shapely.geometry.base import BaseGeometry
from sqlalchemy.orm import Session

from backend.db.models import FieldRecord, MowerRecord, PlanRecord
from backend.fields.frames import frame_of, to_local_geometry
from backend.planning import Segment
from backend.planning.footprint import sweep
from backend.planning.vehicle import plan_params
from protocol.plan_format import properties
from protocol.vehicle import VehicleProfile


def segments_of(plan_geojson: dict[str, Any]) -> list[Segment]:
    """The planner's segments of a stored plan (in the format of :mod:`protocol.plan_format`)."""
    segments = []
    for i, f in enumerate(plan_geojson.get("features", [])):
        _, kind, direction, cutting = properties(f, i)
        coords = np.asarray(f["geometry"]["coordinates"], dtype=float)
        segments.append(Segment(coords, kind, direction, cutting))
    return segments


def mower_refusals(db: Session, plan: PlanRecord, mower: MowerRecord) -> list[str]:
    """Why ``mower`` cannot drive ``plan`` (its announced profile against the plan); a mower that has
    not announced a profile is left to refuse the plan itself when it is dispatched."""
    if mower.vehicle is None:
        return []
    field = db.get_one(FieldRecord, plan.field_id)
    local = to_local_geometry(field.geometry, frame_of(field.origin_lon, field.origin_lat))
    vehicle = VehicleProfile.model_validate(mower.vehicle)
    return refusals(vehicle, plan.params, plan.stats, plan.geojson_local, local)


def refusals(
    vehicle: VehicleProfile,
    params: dict[str, Any],
    stats: dict[str, Any],
    plan_geojson: dict,
    field: BaseGeometry,
) -> list[str]:
    """Why ``vehicle`` cannot drive this stored plan (local metres, in ``field``); empty when it can."""
    radius = stats.get("planned_turn_radius_m")
    out = vehicle.refusals(float(params["cut_width_m"]), None if radius is None else float(radius))
    if out:
        return out
    made_for = params.get("vehicle")
    if made_for is not None:
        same = VehicleProfile.model_validate(made_for)
        if vehicle.same_body(same.footprint) and abs(same.cutter_offset_m - vehicle.cutter_offset_m) < 1e-6:
            return []  # the plan was swept for this very body when it was made
    result = sweep(
        segments_of(plan_geojson), field, plan_params(vehicle), set(stats.get("exempt_segments", []))
    )
    if result.worst is not None:
        k, (x, y), depth = result.worst
        out.append(
            f"this mower's body does not fit the plan: it would leave the field or enter an exclusion zone "
            f"by {depth:.2f} m near ({x:.1f}, {y:.1f}) m of the field's frame, on segment {k}"
        )
    return out
