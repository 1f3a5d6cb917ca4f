"""Search of the swath angle by a cheap objective.

For each candidate bearing (every edge direction of the field, and every 5 degrees) the field less its
headland is cut by swath lines x' = kW (eqs. (4)-(6), on a sparser set of lines for speed) and the time
of the pattern is estimated: straight length at mowing speed plus one line change per interval end, at
the cost of the pattern's manoeuvre, plus the extra driving that staggered line ends (a boundary crossed
obliquely) cause at each line change. The exact plan and the coverage sweep run only once, at the winner.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from backend.planning.headland import inner_region, polygons_of
from backend.planning.swaths import boundary_edges, interval_arrays
from backend.planning.turns import s_curve_length
from backend.planning.types import PlanParams

MAX_LINES = 120
#: what :func:`angle_figures` measures: straight length, interval count, line ends, line step
Figures = tuple[float, int, NDArray[np.float64], int]


MAX_EDGE_CANDIDATES = 24


EDGE_PREFERENCE = 1e-3


def edge_bearings(field: BaseGeometry) -> np.ndarray:
    """Compass bearings (degrees in [0, 180)) of the longest boundary edges."""
    edges = boundary_edges(field)
    d = edges[:, 2:] - edges[:, :2]
    length = np.hypot(d[:, 0], d[:, 1])
    longest = np.argsort(-length, kind="stable")[:MAX_EDGE_CANDIDATES]
    degrees = np.degrees(np.arctan2(d[longest, 0], d[longest, 1]))
    bearings: NDArray[np.float64] = np.round(degrees % 180.0, 6) % 180.0
    return bearings


def candidate_angles(field: BaseGeometry, step_deg: float = 5.0) -> np.ndarray:
    """The longest edges' bearings plus a regular grid of ``step_deg``."""
    grid = np.arange(0.0, 180.0, step_deg)
    return np.unique(np.round(np.concatenate([edge_bearings(field), grid]), 6) % 180.0)


def line_change_seconds(params: PlanParams, pattern: str) -> float:
    w, r = params.cut_width_m, params.turn_radius
    if pattern == "round_trip":
        # every other line change is a reverse S-shift after the mower has run on and backed up the lead
        lead = params.reverse_lead_m
        shift = s_curve_length(w, r, params.shift_sharpness)
        return (2 * shift + lead) / params.turn_speed_mps + params.cusp_time_s
    return (math.pi * r + max(0.0, 2 * r)) / params.turn_speed_mps


def angle_figures(edges_xy: np.ndarray, angle_deg: float, params: PlanParams) -> Figures:
    """Straight length, interval count, line ends and line step of the swath lines at one angle."""
    g = math.radians(angle_deg)
    c, s = math.cos(g), math.sin(g)
    x = np.concatenate([edges_xy[:, 0:1], edges_xy[:, 2:3]], axis=1)
    y = np.concatenate([edges_xy[:, 1:2], edges_xy[:, 3:4]], axis=1)
    xp, yp = c * x - s * y, s * x + c * y  # eq. (4)
    rot = np.column_stack([xp[:, 0], yp[:, 0], xp[:, 1], yp[:, 1]])
    xmin, xmax = rot[:, [0, 2]].min(), rot[:, [0, 2]].max()
    w = params.cut_width_m
    if not (math.isfinite(xmin) and math.isfinite(xmax)):
        return math.inf, 0, np.empty((0, 2)), 1
    n_lines = max(1, math.ceil((xmax - xmin) / w))
    step = max(1, math.ceil(n_lines / MAX_LINES))
    xs = xmin + w / 2 + w * np.arange(0, n_lines, step)
    lines, ya, yb = interval_arrays(rot, xs)
    straight = float((yb - ya).sum()) * step
    changes = len(lines) * step
    if not len(lines):
        return straight, changes, np.empty((0, 2)), step
    # the first interval's start and the last one's end on every line that has any
    new = np.concatenate([[True], lines[1:] != lines[:-1]])
    last = np.concatenate([new[1:], [True]])
    ends = np.column_stack([ya[new], yb[last]])
    return straight, changes, ends, step


def pattern_cost(figures: Figures, params: PlanParams, pattern: str) -> float:
    """Estimated seconds of ``pattern`` from :func:`angle_figures`."""
    straight, changes, ends, step = figures
    if not math.isfinite(straight):
        return math.inf
    extra = _stagger(ends, params, pattern) * step
    return (straight + extra) / params.speed_mps + changes * line_change_seconds(params, pattern)


def angle_cost(edges_xy: np.ndarray, angle_deg: float, params: PlanParams, pattern: str) -> float:
    return pattern_cost(angle_figures(edges_xy, angle_deg, params), params, pattern)


def _stagger(ends: np.ndarray, params: PlanParams, pattern: str) -> float:
    """Extra straight driving that staggered line ends cause at the line changes.

    Round trip: at the top, line k runs on to t = b_{k+1} + Ls and backs up to t; at the bottom the
    same with a. Boustrophedon: the U-turn spans the difference between the two ends.
    """
    if len(ends) < 2:
        return 0.0
    a, b = ends[:, 0], ends[:, 1]
    if pattern != "round_trip":
        return float(np.abs(np.diff(b[::2])).sum() + np.abs(np.diff(a[1::2])).sum()) / 2
    ls = s_curve_length(params.cut_width_m, params.turn_radius, params.shift_sharpness)
    k = np.arange(len(ends) - 1)
    top = k % 2 == 0
    t = np.where(top, b[1:] + ls, a[1:] - ls)
    e = np.where(top, np.maximum(b[:-1], t), np.minimum(a[:-1], t))
    own = np.where(top, b[:-1], a[:-1])
    return float((np.abs(e - own) + np.abs(e - t)).sum())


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


def rank_angles(
    field: BaseGeometry, params: PlanParams, patterns: Sequence[str], passes: int
) -> dict[str, list[tuple[float, float]]]:
    """For each pattern, (estimated seconds, bearing) of every candidate angle, best first.

    Within 0.1 % of the best, swaths parallel to a field edge are ranked first: whole strips along that
    edge and square line ends, which the estimate cannot see.
    """
    region, edges = _swath_area(field, params, passes)
    angles = candidate_angles(region)
    along_edge = set(np.round(edge_bearings(region), 6).tolist())
    figures = [angle_figures(edges, float(a), params) for a in angles]
    out = {}
    for pattern in patterns:
        costs = [(pattern_cost(f, params, pattern), float(a)) for f, a in zip(figures, angles, strict=True)]
        best = min(c for c, _ in costs)
        key = {
            a: (0 if round(a, 6) in along_edge and c <= best * (1 + EDGE_PREFERENCE) else 1, c)
            for c, a in costs
        }
        out[pattern] = sorted(costs, key=lambda ca: (key[ca[1]], ca[0], ca[1]))
    return out


def shortlist(ranked: list[tuple[float, float]], region: BaseGeometry, spread: float = 0.01) -> list[float]:
    """The best angle and the best other edge-parallel angle within ``spread`` of its cost."""
    best_cost, best = ranked[0]
    edges = set(np.round(edge_bearings(region), 6).tolist())
    for cost, a in ranked[1:]:
        if round(a, 6) in edges and abs(a - best) > 1e-6 and cost <= best_cost * (1 + spread):
            return [best, a]
    return [best]
