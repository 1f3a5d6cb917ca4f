"""Figures and checks of a finished plan: the coverage sweep and the hard constraints.

- Coverage: every cutting segment swept by a bar of width W (the path buffered by W/2 with flat ends),
  united, clipped to the field; the rest of the field is the predicted missed area.
- Constraints: the footprint (path buffered by W/2, round ends) stays inside the field and out of every
  exclusion zone, within 1 mm; no curve is tighter than R, forward or reverse, cusps included, and no
  single vertex turns more than a sampled arc of radius R would; on curves
  points are 0.25 m apart or closer; consecutive segments join.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from backend.planning.types import Segment

TOLERANCE_M = 1e-3
#: relative tolerance on the driven radius: chord sampling of polygon operations (0.5 %, 1.4 cm at R = 2.77 m)
RADIUS_TOLERANCE = 5e-3
CURVE_SPACING_M = 0.25


def swept(segments: Sequence[Segment], cut_width: float) -> BaseGeometry:
    """Ground the cutter covers along the cutting segments (a bar of width W: flat ends, round joins)."""
    lines = [shapely.linestrings(s.coords) for s in segments if s.cutting and len(s.coords) > 1]
    if not lines:
        return shapely.Polygon()
    strips = shapely.buffer(
        np.array(lines, dtype=object), cut_width / 2, cap_style="flat", join_style="round"
    )
    return shapely.union_all(strips)


def uncut(segments: Sequence[Segment], field: BaseGeometry, cut_width: float) -> BaseGeometry:
    """What of ``field`` the cutting segments leave uncut."""
    return field.difference(swept(segments, cut_width))


def covered_area(segments: Sequence[Segment], field: BaseGeometry, cut_width: float) -> float:
    return float(shapely.intersection(swept(segments, cut_width), field).area)


def missed_fraction(segments: Sequence[Segment], field: BaseGeometry, cut_width: float) -> float:
    area = field.area
    return max(0.0, 1.0 - covered_area(segments, field, cut_width) / area) if area > 0 else 0.0


MIN_CHORD_M = 1e-4


def thin(coords: np.ndarray, min_chord: float = MIN_CHORD_M) -> np.ndarray:
    """Drop points closer than ``min_chord`` to the previous kept point (numerical dust, not geometry)."""
    if len(coords) < 2 or bool((np.hypot(*np.diff(coords, axis=0).T) >= min_chord).all()):
        return coords  # nothing to drop (the usual case), without walking the points one by one
    keep = [0]
    for i in range(1, len(coords)):
        if np.hypot(*(coords[i] - coords[keep[-1]])) >= min_chord:
            keep.append(i)
    if len(coords) > 1 and keep[-1] != len(coords) - 1 and len(keep) > 1:
        keep[-1] = len(coords) - 1
    return coords[keep]


def vehicle_headings(segments: Sequence[Segment]) -> tuple[np.ndarray, np.ndarray]:
    """Heading of the mower body (not of its motion) along every chord of the path, and chord lengths."""
    heads, lens = [], []
    for s in segments:
        d = np.diff(thin(s.coords), axis=0)
        ln = np.hypot(d[:, 0], d[:, 1])
        h = np.arctan2(d[:, 1], d[:, 0]) + (math.pi if s.direction == "reverse" else 0.0)
        heads.append(h)
        lens.append(ln)
    if not heads:
        return np.empty(0), np.empty(0)
    return np.concatenate(heads), np.concatenate(lens)


CURVATURE_WINDOW_M = 0.5


def _turning(segments: Sequence[Segment]) -> tuple[np.ndarray, np.ndarray]:
    """Body heading change at every vertex of the path and the path length between chord midpoints."""
    h, ln = vehicle_headings(segments)
    if len(h) < 2:
        return np.empty(0), np.empty(0)
    dth = (np.diff(h) + math.pi) % (2 * math.pi) - math.pi
    return dth, (ln[:-1] + ln[1:]) / 2


def min_turn_radius(segments: Sequence[Segment], window: float = CURVATURE_WINDOW_M) -> float:
    """Smallest radius driven, cusps included: heading change over every stretch of ``window`` metres.

    On a polyline the heading changes only at vertices, so curvature is measured as the net heading change
    across a short stretch divided by its length; a sampled arc of radius R measures R whatever its chord
    lengths, and the chord-level jitter of polygon operations does not count as a curve. A single sharp
    kink is caught by :func:`max_kink`.
    """
    dth, span = _turning(segments)
    if not len(dth):
        return math.inf
    cum_t = np.concatenate([[0.0], np.cumsum(dth)])
    cum_s = np.concatenate([[0.0], np.cumsum(span)])
    j = np.searchsorted(cum_s, cum_s + window, side="left")
    j = np.minimum(j, len(cum_s) - 1)
    length = cum_s[j] - cum_s
    turn = np.abs(cum_t[j] - cum_t)
    ok = length > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(ok & (turn > 1e-9), np.maximum(length, window) / turn, math.inf)
    return float(r.min())


def max_kink(segments: Sequence[Segment]) -> float:
    """Largest heading change at a single vertex (radians)."""
    dth, _ = _turning(segments)
    return float(np.abs(dth).max()) if len(dth) else 0.0


def kink_limit(radius: float) -> float:
    """A sampled arc turns by at most CURVE_STEP / R per vertex; allow half as much again."""
    return max(0.1, 1.5 * 0.2 / max(radius, 1e-3))


def max_curve_spacing(segments: Sequence[Segment], radius: float) -> float:
    """Longest chord that is part of a curve.

    A chord lies on a curve when the heading turns, over the chord, faster than a radius of 4 R would:
    half the turning at each of its end vertices, divided by its length. A long straight that meets an
    arc tangentially turns only by half an arc step at its end, so it is not a curve.
    """
    worst = 0.0
    limit = 1.0 / (4 * max(radius, 1e-3))
    for s in segments:
        d = np.diff(thin(s.coords), axis=0)
        ln = np.hypot(d[:, 0], d[:, 1])
        if len(ln) < 2:
            continue
        h = np.arctan2(d[:, 1], d[:, 0])
        dth = np.abs((np.diff(h) + math.pi) % (2 * math.pi) - math.pi)
        turn = np.zeros(len(ln))
        turn[:-1] += dth / 2
        turn[1:] += dth / 2
        curve = turn / ln > limit
        if curve.any():
            worst = max(worst, float(ln[curve].max()))
    return worst


def footprint_violations(
    segments: Sequence[Segment], field: BaseGeometry, cut_width: float, exempt: Sequence[int] = ()
) -> int:
    """Number of segments whose footprint leaves the field or enters an exclusion zone by more than 1 mm."""
    allowed = field.buffer(-(cut_width / 2 - TOLERANCE_M), quad_segs=64)
    shapely.prepare(allowed)
    skip = set(exempt)
    lines = [
        shapely.linestrings(s.coords) for i, s in enumerate(segments) if i not in skip and len(s.coords) > 1
    ]
    if not lines:
        return 0
    inside = shapely.contains(allowed, np.array(lines, dtype=object))
    return int((~inside).sum())


def gaps(segments: Sequence[Segment], exempt: Sequence[int] = ()) -> float:
    """Largest jump between the end of one segment and the start of the next."""
    skip = set(exempt)
    worst = 0.0
    for i, (a, b) in enumerate(itertools.pairwise(segments)):
        if i + 1 in skip:
            continue
        worst = max(worst, float(np.hypot(*(b.coords[0] - a.coords[-1]))))
    return worst


def check_constraints(
    segments: Sequence[Segment],
    field: BaseGeometry,
    cut_width: float,
    radius: float,
    exempt: Sequence[int] = (),
) -> dict[str, Any]:
    """All hard constraints at once; ``ok`` is True when every one holds. ``exempt`` lists transits
    between separate parts of a multi-part field, which cannot stay inside it."""
    # curvature within each stretch driven in one direction (at a cusp the mower stops and may steer
    # freely), heading continuity (kinks) along the whole path, cusps included
    rmin = min(
        (min_turn_radius(part) for run in _runs(segments, exempt) for part in _by_direction(run)),
        default=math.inf,
    )
    spacing = max_curve_spacing(segments, radius)
    kink = max((max_kink(run) for run in _runs(segments, exempt)), default=0.0)
    out = {
        "max_kink_deg": math.degrees(kink),
        "footprint_violations": footprint_violations(segments, field, cut_width, exempt),
        "min_radius_m": rmin,
        "max_curve_spacing_m": spacing,
        "max_gap_m": gaps(segments, exempt),
    }
    out["ok"] = (
        out["footprint_violations"] == 0
        and rmin >= radius * (1 - RADIUS_TOLERANCE) - 1e-6
        and spacing <= CURVE_SPACING_M + 1e-9
        and kink <= kink_limit(radius)
        and out["max_gap_m"] <= TOLERANCE_M
    )
    return out


def _by_direction(run: list[Segment]) -> list[list[Segment]]:
    parts: list[list[Segment]] = []
    for s in run:
        if parts and parts[-1][-1].direction == s.direction:
            parts[-1].append(s)
        else:
            parts.append([s])
    return parts


def _runs(segments: Sequence[Segment], exempt: Sequence[int]) -> list[list[Segment]]:
    skip = set(exempt)
    runs: list[list[Segment]] = [[]]
    for i, s in enumerate(segments):
        if i in skip:
            runs.append([])
            continue
        runs[-1].append(s)
    return [r for r in runs if r]
