"""Input checks with messages that say what is wrong and where."""

from __future__ import annotations

import math
import re

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.validation import explain_validity

from backend.planning.types import PlanningError

#: grid to which a field is snapped to test that it stays valid in any frame (far below GNSS precision)
SNAP_M = 1e-6


def _where(reason: str) -> str:
    m = re.match(r"\s*([^\[]+)\[\s*([-0-9.eE+]+)\s+([-0-9.eE+]+)\s*\]", reason)
    if not m:
        return reason.lower()
    what, x, y = m.group(1).strip().lower(), float(m.group(2)), float(m.group(3))
    return f"{what} at ({x:.6g}, {y:.6g})"


def check_field(geom: BaseGeometry) -> Polygon | MultiPolygon:
    """Return the field if it is a usable polygon, else raise :class:`PlanningError`."""
    if not isinstance(geom, Polygon | MultiPolygon):
        raise PlanningError(f"field must be a Polygon or MultiPolygon, got {geom.geom_type}")
    if geom.is_empty:
        raise PlanningError("field polygon is empty")
    coords = shapely.get_coordinates(geom)
    if not np.isfinite(coords).all():
        i = int(np.nonzero(~np.isfinite(coords).all(axis=1))[0][0])
        raise PlanningError(f"field has a non-finite coordinate (vertex {i}: {coords[i].tolist()})")
    if not geom.is_valid:
        raise PlanningError(f"field polygon is invalid: {_where(explain_validity(geom))}")
    snapped = shapely.set_precision(geom, SNAP_M, mode="pointwise")
    if not snapped.is_valid:
        # valid only by less than a micrometre (a boundary that doubles back on itself, a spike with
        # no width): the planner's rotated frames would see it as self-intersecting
        raise PlanningError(
            f"field boundary folds back onto itself (closer than {SNAP_M * 1e6:g} micrometre): "
            f"{_where(explain_validity(snapped))}"
        )
    if geom.area <= 0 or not math.isfinite(geom.area):
        raise PlanningError("field polygon has no area")
    return geom
