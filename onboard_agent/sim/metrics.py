"""Figures of a simulated run: cross-track statistics, missed (unmowed) area, settling distance."""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

from onboard_agent.plan import Plan


def error_stats(e: np.ndarray) -> dict[str, float]:
    if len(e) == 0:
        return {"rms": math.nan, "p95": math.nan, "max": math.nan}
    a = np.abs(e)
    return {
        "rms": float(np.sqrt(np.mean(e * e))),
        "p95": float(np.percentile(a, 95)),
        "max": float(np.max(a)),
    }


def cutting_runs(xy: np.ndarray, cutting: np.ndarray, segment: np.ndarray) -> list[np.ndarray]:
    """Polylines of the cutter centre while cutting, split where the segment changes.

    The blade switches at the track sample nearest the segment boundary: each run is extended by one sample on
    either side (at 10 Hz and 1.5 m/s that is at most 15 cm).
    """
    runs: list[np.ndarray] = []
    n = len(xy)
    i = 0
    while i < n:
        if not cutting[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and cutting[j + 1] and segment[j + 1] == segment[i]:
            j += 1
        lo, hi = max(i - 1, 0), min(j + 1, n - 1)
        if hi > lo:
            runs.append(xy[lo : hi + 1])
        i = j + 1
    return runs


def mowed_area(runs: list[np.ndarray], cut_width: float) -> BaseGeometry:
    polys = []
    for run in runs:
        line = LineString(run).simplify(0.002)
        polys.append(line.buffer(cut_width / 2.0, cap_style="flat", join_style="round", quad_segs=4))
    return unary_union(polys)


def planned_area(plan: Plan, cut_width: float) -> BaseGeometry:
    """Stand-in for the field when none is given: the buffered union of the planned cutting segments."""
    polys = [
        LineString(s.points).buffer(cut_width / 2.0, cap_style="flat", join_style="round", quad_segs=4)
        for s in plan.segments
        if s.cutting
    ]
    return unary_union(polys)


def missed_fraction(field: BaseGeometry, mowed: BaseGeometry) -> float:
    if field.is_empty or field.area <= 0:
        return math.nan
    return float(field.difference(mowed).area / field.area)


def settling_distance(dist: np.ndarray, e: np.ndarray, band: float = 0.05) -> float:
    """Distance travelled until |e| < band and stays so for the rest of the samples (nan if never)."""
    outside = np.nonzero(np.abs(e) >= band)[0]
    if len(outside) == 0:
        return 0.0
    last = int(outside[-1])
    if last + 1 >= len(e):
        return math.nan
    return float(dist[last + 1] - dist[0])
