"""Search of the swath angle by a cheap objective.

For each candidate bearing (every edge direction of the field, and every 5 degrees) the field less its
headland is cut by swath lines x' = kW (eqs. (4)-(6), on a sparser set of lines for speed) and the time
of the pattern is estimated: straight length at mowing speed plus one line change per interval end, at
the cost of the pattern's manoeuvre. The exact plan and the coverage sweep run only once, at the winner.
"""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry.base import BaseGeometry

from backend.planning.headland import inner_region, polygons_of
from backend.planning.swaths import boundary_edges, line_intervals
from backend.planning.turns import s_curve_length
from backend.planning.types import PlanParams

MAX_LINES = 120


MAX_EDGE_CANDIDATES = 24


def candidate_angles(field: BaseGeometry, step_deg: float = 5.0) -> np.ndarray:
    """Compass bearings (degrees in [0, 180)) of the longest boundary edges, plus a regular grid."""
    edges = boundary_edges(field)
    d = edges[:, 2:] - edges[:, :2]
    length = np.hypot(d[:, 0], d[:, 1])
    longest = np.argsort(-length, kind="stable")[:MAX_EDGE_CANDIDATES]
    bearings = np.degrees(np.arctan2(d[longest, 0], d[longest, 1])) % 180.0
    grid = np.arange(0.0, 180.0, step_deg)
    return np.unique(np.round(np.concatenate([bearings, grid]), 6) % 180.0)


def line_change_seconds(params: PlanParams, pattern: str) -> float:
    w, r = params.cut_width_m, params.turn_radius
    if pattern == "round_trip":
        return 2 * s_curve_length(w, r) / params.turn_speed_mps + params.cusp_time_s
    return (math.pi * r + max(0.0, 2 * r)) / params.turn_speed_mps


def angle_cost(edges_xy: np.ndarray, angle_deg: float, params: PlanParams, pattern: str) -> float:
    g = math.radians(angle_deg)
    c, s = math.cos(g), math.sin(g)
    x = np.concatenate([edges_xy[:, 0:1], edges_xy[:, 2:3]], axis=1)
    y = np.concatenate([edges_xy[:, 1:2], edges_xy[:, 3:4]], axis=1)
    xp, yp = c * x - s * y, s * x + c * y  # eq. (4)
    rot = np.column_stack([xp[:, 0], yp[:, 0], xp[:, 1], yp[:, 1]])
    xmin, xmax = rot[:, [0, 2]].min(), rot[:, [0, 2]].max()
    w = params.cut_width_m
    n_lines = max(1, math.ceil((xmax - xmin) / w))
    step = max(1, math.ceil(n_lines / MAX_LINES))
    xs = xmin + w / 2 + w * np.arange(0, n_lines, step)
    iv = line_intervals(rot, xs)
    straight = sum(float((i[:, 1] - i[:, 0]).sum()) for i in iv) * step
    changes = sum(len(i) for i in iv) * step
    return straight / params.speed_mps + changes * line_change_seconds(params, pattern)


def _swath_area(field: BaseGeometry, params: PlanParams, passes: int) -> tuple[BaseGeometry, np.ndarray]:
    parts = polygons_of(field)
    region = max(parts, key=lambda p: p.area) if parts else field
    inner = inner_region(region, params.cut_width_m, passes, 0.0)
    if inner.is_empty or inner.area < 0.05 * region.area:
        inner = region
    return region, boundary_edges(inner)


def estimate(field: BaseGeometry, params: PlanParams, pattern: str, passes: int, angle_deg: float) -> float:
    """Estimated seconds of the pattern at a given angle (the cheap objective)."""
    _, edges = _swath_area(field, params, passes)
    return angle_cost(edges, angle_deg, params, pattern)


def search_angle(field: BaseGeometry, params: PlanParams, pattern: str, passes: int) -> tuple[float, float]:
    """Bearing (degrees clockwise from +y) of the swaths that minimises the estimated time, and that time."""
    region, edges = _swath_area(field, params, passes)
    best_angle, best_cost = 0.0, math.inf
    for a in candidate_angles(region):
        cost = angle_cost(edges, float(a), params, pattern)
        if cost < best_cost - 1e-9:
            best_angle, best_cost = float(a), cost
    return best_angle, best_cost
