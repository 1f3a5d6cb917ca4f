"""A plan as a user asks for it: "auto" or a number for each choice the planner can make, the vehicle as a
profile or as two numbers, and the refusals of a request no plan can answer before any planning is done.

The API, the ``mowfleet plan`` command and the scheduler ask for plans through this module, so the same
request is resolved the same way and refused with the same words everywhere (docs/ARCHITECTURE.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from shapely.geometry import MultiPolygon, Polygon

from backend.planning.planner import plan_field
from backend.planning.types import Plan, PlanningError, PlanParams
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile

AUTO = "auto"
MAX_SWATHS_KM = 2000.0  # a plan far beyond any day's mowing is refused before planning

N = TypeVar("N", int, float)


class RequestError(ValueError):
    """A request the user must word differently (not a field no plan fits); the message says how."""


def auto_or(value: object, cast: Callable[[Any], N], name: str) -> N | None:
    """A choice left to the planner ("auto", or nothing given) as None; a number as that number."""
    if value is None or value == AUTO:
        return None
    if isinstance(value, bool):
        raise RequestError(f"{name} must be a number or {AUTO}, got {value!r}")
    try:
        out = cast(value)
    except (TypeError, ValueError) as exc:
        raise RequestError(f"{name} must be a number or {AUTO}, got {value!r}") from exc
    if isinstance(out, float) and not math.isfinite(out):
        raise RequestError(f"{name} must be finite, got {value!r}")
    return out


def request_params(
    vehicle: VehicleProfile | None,
    cut_width_m: float | None = None,
    min_turn_radius_m: float | None = None,
    **options: Any,
) -> PlanParams:
    """The planner's parameters for a vehicle profile, or for a cut width and a turning radius without one.

    ``options`` are further :class:`PlanParams` fields (pattern, headland passes and angle resolved by
    :func:`auto_or`, tracker options)."""
    if vehicle is not None:
        return plan_params(vehicle, **options)
    if cut_width_m is None or min_turn_radius_m is None:
        raise RequestError("a plan needs a vehicle profile, or both a cut width and a minimum turning radius")
    return PlanParams(cut_width_m=cut_width_m, min_turn_radius_m=min_turn_radius_m, **options)


def refuse_oversized(area_m2: float, cut_width_m: float) -> None:
    """A plan is about area / W of swaths; one far beyond any day's mowing is refused before planning."""
    swaths_km = area_m2 / cut_width_m / 1000.0
    if swaths_km > MAX_SWATHS_KM:
        raise PlanningError(
            f"a {cut_width_m:g} m cut over {area_m2 / 1e4:.1f} ha makes about {swaths_km:,.0f} km of swaths; "
            f"a plan holds at most {MAX_SWATHS_KM:,.0f} km (split the field or use a wider cut)"
        )


def refuse_turns_that_cannot_fit(local: Polygon | MultiPolygon, radius_m: float) -> None:
    """A mower whose turning circle is wider than the field is long cannot turn anywhere in it."""
    corners = np.asarray(local.minimum_rotated_rectangle.exterior.coords)
    length = float(np.hypot(*np.diff(corners, axis=0).T).max())
    if 2 * radius_m > length:
        raise PlanningError(
            f"a mower turning on {radius_m:g} m needs {2 * radius_m:g} m to turn, "
            f"and the field is {length:.1f} m long"
        )


def refuse_unplannable(local: Polygon | MultiPolygon, params: PlanParams) -> None:
    """The refusals of a request, cheapest first; each raises :class:`PlanningError`."""
    refuse_oversized(local.area, params.cut_width_m)
    refuse_turns_that_cannot_fit(local, params.min_turn_radius_m)


def plan_request(local: Polygon | MultiPolygon, params: PlanParams) -> Plan:
    """The plan of a field (local metres) for a request, or :class:`PlanningError` saying why none."""
    refuse_unplannable(local, params)
    return plan_field(local, params)
