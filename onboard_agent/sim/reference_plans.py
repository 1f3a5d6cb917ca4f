"""Reference plans for the simulated mower: round-trip straight-line plans (the seed paper's pattern) as plan
GeoJSON.

This is not the coverage planner; it only builds the plans that the tracking benchmark and tests drive:
parallel swaths along y, ``width`` apart, alternately driven forward and in reverse, joined by S-shaped
lateral shifts of two arcs of radius ``turn_radius`` (>= the 2.77 m minimum turning radius) beyond the swath
ends, with a cusp (stop and change of direction) after each shift. Curves are sampled every ``step`` metres.

Each swath runs on straight for 1.5 m before its S-shift (a lead-out).

- :func:`paper_experiment_plan`: the paper's section VI experiment: start (-1, 0), lines 1.2 m apart along y
  at x = 0 .. 8.4 (eight lines, forward/backward alternately as in its Fig. 12), end (8.4, 0). The paper gives
  no line length; 30 m is used.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from shapely.geometry import Polygon, box, mapping

from protocol.plan_format import Direction, Kind, PlanCollection, PlanFeature, plan_feature, reprojected
from protocol.plan_format import collection as plan_collection


def _line(y0: float, y1: float, x: float, step: float) -> np.ndarray:
    n = max(1, math.ceil(abs(y1 - y0) / step))
    ys = np.linspace(y0, y1, n + 1)
    return np.column_stack([np.full_like(ys, x), ys])


def s_shift(
    start: tuple[float, float], travel_sign: int, shift: float, radius: float, step: float
) -> np.ndarray:
    """Two tangent arcs moving ``shift`` metres in +x while travelling along ``travel_sign`` * y."""
    phi = math.acos(1.0 - abs(shift) / (2.0 * radius))
    n = max(2, math.ceil(radius * phi / step))
    th = np.linspace(0.0, phi, n + 1)
    lat1 = radius * (1.0 - np.cos(th))
    lon1 = radius * np.sin(th)
    total_lon = 2.0 * radius * math.sin(phi)
    lat2 = shift - lat1[::-1]
    lon2 = total_lon - lon1[::-1]
    lat = np.concatenate([lat1, lat2[1:]])
    lon = np.concatenate([lon1, lon2[1:]])
    return np.column_stack([start[0] + lat, start[1] + travel_sign * lon])


def _feature(seq: int, kind: Kind, direction: Direction, cutting: bool, pts: np.ndarray) -> PlanFeature:
    coords = [[round(float(x), 6), round(float(y), 6)] for x, y in pts]
    return plan_feature(seq, kind, direction, cutting, coords)


def round_trip_plan(
    lines: list[tuple[float, float, float]],
    width: float,
    turn_radius: float = 3.2,
    step: float = 0.25,
    lead_out: float = 1.5,
) -> list[PlanFeature]:
    """Features for swaths ``(x, y_lo, y_hi)`` (increasing x, ``width`` apart), even ones forward.

    Each swath runs on straight for ``lead_out`` metres before its S-shift, so that the cutter (ahead of the
    rear axle forward, behind it in reverse) leaves the swath before the steering starts to turn.
    """
    feats: list[PlanFeature] = []
    delta = 2.0 * turn_radius * math.sin(math.acos(1.0 - width / (2.0 * turn_radius)))

    def add(kind: Kind, direction: Direction, cutting: bool, pts: np.ndarray) -> None:
        if len(pts) >= 2 and math.dist(pts[0], pts[-1]) > 1e-6:
            feats.append(_feature(len(feats), kind, direction, cutting, pts))

    for k, (x, lo, hi) in enumerate(lines):
        fwd = k % 2 == 0
        if fwd:
            add("swath", "forward", True, _line(lo, hi, x, step))
        else:
            add("swath", "reverse", True, _line(hi, lo, x, step))
        if k + 1 == len(lines):
            break
        nx, nlo, nhi = lines[k + 1]
        if fwd:  # top: forward S-shift, cusp, reverse into the next swath
            ya = max(hi, nhi) + lead_out
            add("transit", "forward", False, _line(hi, ya, x, step))
            add("turn", "forward", False, s_shift((x, ya), +1, nx - x, turn_radius, step))
            add("transit", "reverse", False, _line(ya + delta, nhi, nx, step))
        else:  # bottom: reverse S-shift, cusp, forward into the next swath
            yb = min(lo, nlo) - lead_out
            add("transit", "reverse", False, _line(lo, yb, x, step))
            add("turn", "reverse", False, s_shift((x, yb), -1, nx - x, turn_radius, step))
            add("transit", "forward", False, _line(yb - delta, nlo, nx, step))
    return feats


def collection(features: list[PlanFeature], field: Polygon, **extra: Any) -> PlanCollection:
    return plan_collection(features, field=mapping(field), **extra)


def paper_experiment_plan(
    width: float = 1.2, length: float = 30.0, n_lines: int = 8, turn_radius: float = 3.2, step: float = 0.25
) -> PlanCollection:
    lines = [(k * width, 0.0, length) for k in range(n_lines)]
    field = box(-width / 2.0, 0.0, (n_lines - 0.5) * width, length)
    return collection(round_trip_plan(lines, width, turn_radius, step), field, start=[-1.0, 0.0])


def straight_plan(
    length: float = 40.0, direction: Direction = "forward", step: float = 0.25
) -> PlanCollection:
    """One swath along x = 0; forward it runs from (0, 0) to (0, length), in reverse back from (0, length)."""
    pts = _line(0.0, length, 0.0, step) if direction == "forward" else _line(length, 0.0, 0.0, step)
    return collection([_feature(0, "swath", direction, True, pts)], box(-0.6, 0.0, 0.6, length))


def to_wgs84(doc: Mapping[str, Any], lon0: float, lat0: float) -> dict[str, Any]:
    """The same plan with WGS84 coordinates in a local frame at ``(lon0, lat0)`` (sets ``origin``)."""
    from protocol.geo import LocalFrame

    frame = LocalFrame(lon0, lat0)
    out = {**reprojected(doc, frame.coords_to_wgs84), "origin": [lon0, lat0]}
    if "start" in doc:
        out["start"] = list(frame.to_wgs84(*doc["start"]))
    if "field" in doc:
        ring = frame.coords_to_wgs84(doc["field"]["coordinates"][0])
        out["field"] = {"type": "Polygon", "coordinates": [[list(c) for c in ring]]}
    return out
