"""The whole vehicle is the footprint: its body swept along the plan stays in the field.

:func:`fitted` (what :func:`~backend.planning.planner.plan_field` calls) does three things:

- :func:`planning_region` takes the body's margin off the field before planning. The planner keeps the
  deck (a disc of radius W/2 around the cutter) inside the region it plans; every point of the body lies
  within ``rho`` of the cutter, whatever the pose, so a margin ``m = rho - W/2`` keeps the body in the
  field on every path the planner may make. (Bounds from the steady turn alone, the body's half width and
  its farthest point from the turn's centre, fall short by 0.1 to 0.2 m where a reverse S-shift or a
  transit swings the body before it settles, and then the field must be planned twice.) Pieces of the
  field that the body cannot reach (behind a gap narrower than the mower) are left out and reported.
- :func:`sweep` sweeps the body along the plan, forward and in reverse, turns and transits included.
  The rear axle is the tractrix of the cutter path (the body pose a real drive has), the outline is placed
  at every pose and the convex hull of each two consecutive outlines is the area swept between them
  (exact on straights, where the body translates). Every hull must lie in the field and out of every
  exclusion zone (1 mm tolerance); the smallest distance from a hull to the boundary is the body
  clearance.
- Should the body still reach out (by more than the tolerance: a plan made by hand, numerical dust), the
  margin grows by how far it reached and the deck's path is planned again, at most :data:`MAX_ATTEMPTS`
  times; a plan that still fails is refused with the place named. The stats then gain the sweep's
  figures, the hard constraints (:func:`metrics.check_constraints`), the missed area of the whole field
  and its unmowed regions with the reason each is unmowed.

Without a body outline (a plan made from numbers alone) the body is the deck itself, its disc swept
exactly, as the planner's own footprint constraint does.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from backend.planning import metrics, parallel
from backend.planning.cleanup import apart
from backend.planning.edges import Body, edge_passes, reach_band
from backend.planning.figures import route_figures
from backend.planning.headland import polygons_of
from backend.planning.reverse import (
    MAX_REVERSE_RUN_M,
    limit_reverse_runs,
    remap,
    routers_for,
)
from backend.planning.types import Plan, PlanningError, PlanParams, Segment
from protocol.vehicle import tractrix

TOLERANCE_M = metrics.TOLERANCE_M
POSE_STEP_M = 0.25  # body poses are sampled this often while the body turns
DECK_DEPTH_M = 0.01  # the deck as a body when there is no outline
MIN_REGION_M2 = 0.5  # unmowed pieces smaller than this are not listed
MAX_REGIONS = 50
MAX_ATTEMPTS = 3
MARGIN_STEP_M = 0.02  # added to how far the body reached out, when the margin grows
CHORD_SLACK_M = 0.005
#: pairs of poses whose cutter points are at most this far apart (m) and deep inside the field are not
#: checked one by one: their hulls cannot reach the edge (:func:`_near_edges`)
DEEP_STEP_M = 0.5
#: how much farther than the body's reach (m) such a pair keeps from every edge: more than the inset's
#: chords fall short of its arcs, and the least clearance a skipped hull can have
DEEP_CLEARANCE_M = 0.05


def outline(params: PlanParams) -> np.ndarray:
    """The body outline (K, 2) in the vehicle frame; the deck bar without one."""
    if params.footprint is not None:
        return np.asarray(params.footprint, dtype=float)
    d, h, e = params.reference_offset_m, params.cut_width_m / 2, DECK_DEPTH_M / 2
    return np.array([(d - e, -h), (d + e, -h), (d + e, h), (d - e, h)])


def body_margin(params: PlanParams) -> float:
    """How much farther than the deck's W/2 the body reaches from the cutter, in any pose."""
    pts = outline(params)
    rho = float(np.hypot(pts[:, 0] - params.reference_offset_m, pts[:, 1]).max())
    reach = rho - params.cut_width_m / 2
    # the polygons of the offset field fall short of their arcs by up to a few millimetres
    return reach + CHORD_SLACK_M if reach > TOLERANCE_M else 0.0


@dataclass
class Region:
    """The part of the field the planner plans in, and what was left out and why."""

    geom: BaseGeometry
    margin: float
    cut_off: list[Polygon] = field(default_factory=list)  # pieces behind a gap narrower than the body


def planning_region(whole: BaseGeometry, margin: float, cut_width: float) -> Region:
    """Where the deck may go: within each part of the field, the places the cutter centre can reach,
    ``margin + W/2`` from every edge, joined to the largest such place, grown back by W/2."""
    if margin <= TOLERANCE_M:
        return Region(whole, 0.0)
    kept, cut_off = [], []
    for part in polygons_of(whole):
        reach = part.buffer(-(margin + cut_width / 2), quad_segs=16)
        pieces = sorted(polygons_of(reach), key=lambda g: -g.area)
        if pieces:
            kept.extend(polygons_of(pieces[0].buffer(cut_width / 2, quad_segs=16)))
            cut_off.extend(pieces[1:])
    if not kept:
        raise PlanningError(
            f"field is too narrow for this mower's body: it reaches {margin:.2f} m beyond its deck, and "
            "nowhere is it that far from every edge"
        )
    geom = kept[0] if len(kept) == 1 else MultiPolygon(kept)
    return Region(geom, margin, cut_off)


def _legs(segments: list[Segment], exempt: set[int]) -> list[tuple[list[int], str]]:
    """Consecutive segments driven in one direction, split where a transit between parts is exempt."""
    legs: list[tuple[list[int], str]] = []
    for i, s in enumerate(segments):
        if i in exempt or len(s.coords) < 2:
            legs.append(([], ""))
            continue
        if legs and legs[-1][1] == s.direction:
            legs[-1][0].append(i)
        else:
            legs.append(([i], s.direction))
    return [leg for leg in legs if leg[0]]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.hypot(v[0], v[1])), 1e-12)


def _along(pts: np.ndarray) -> np.ndarray:
    return np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))))


def body_poses(segments: list[Segment], d: float, exempt: set[int]) -> tuple[np.ndarray, np.ndarray]:
    """Rear-axle poses (x, y, yaw of the body) along the plan and the segment of each; a row of NaN
    separates legs (at a cusp the mower stops, and an exempt transit is not swept)."""
    poses, owner = [], []
    body = None
    for idx, direction in _legs(segments, exempt):
        cutter = np.vstack([segments[idx[0]].coords[:1]] + [segments[k].coords[1:] for k in idx])
        keep = np.concatenate(([True], np.hypot(*np.diff(cutter, axis=0).T) > 1e-9))
        cutter = cutter[keep]
        if len(cutter) < 2:
            continue
        ends = np.cumsum([0.0] + [segments[k].length for k in idx])
        if d <= 0:
            rear, station = cutter, _along(cutter)
            heading = np.diff(cutter, axis=0)
            heading = np.vstack([heading, heading[-1:]]) * (1.0 if direction == "forward" else -1.0)
        else:
            if direction == "forward":
                b0 = body if body is not None else _unit(cutter[1] - cutter[0])
                rear, station = tractrix(cutter, d, b0, POSE_STEP_M)
            else:
                rear, station = tractrix(cutter[::-1], d, _unit(cutter[-2] - cutter[-1]), POSE_STEP_M)
                rear, station = rear[::-1], _along(cutter)[-1] - station[::-1]
            s = _along(cutter)
            tip = np.column_stack([np.interp(station, s, cutter[:, 0]), np.interp(station, s, cutter[:, 1])])
            heading = tip - rear
        yaw = np.arctan2(heading[:, 1], heading[:, 0])
        body = _unit(heading[-1])
        seg = np.asarray(idx)[np.clip(np.searchsorted(ends, station, side="right") - 1, 0, len(idx) - 1)]
        poses += [np.column_stack([rear, yaw]), np.full((1, 3), np.nan)]
        owner += [seg, np.array([-1])]
    if not poses:
        return np.empty((0, 3)), np.empty(0, dtype=int)
    return np.vstack(poses), np.concatenate(owner)


def swept_hulls(
    poses: np.ndarray, pts: np.ndarray, near: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Convex hulls of the outline at each two consecutive poses, and the index of the first pose;
    ``near``, if given: only the pairs it marks (by their first pose)."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    xs = poses[:, 0:1] + c * pts[:, 0] - s * pts[:, 1]
    ys = poses[:, 1:2] + s * pts[:, 0] + c * pts[:, 1]
    corners = np.stack([xs, ys], axis=-1)  # (N, K, 2)
    pair = np.isfinite(poses[:-1, 0]) & np.isfinite(poses[1:, 0])
    first = np.nonzero(pair if near is None else pair & near)[0]
    pairs = np.concatenate([corners[first], corners[first + 1]], axis=1)
    return shapely.convex_hull(shapely.multipoints(pairs)), first


@dataclass
class Sweep:
    violations: int  # segments along which the body leaves the field or enters an exclusion zone
    clearance_m: float  # smallest distance from the body to the boundary
    worst: tuple[int, tuple[float, float], float] | None  # the worst violation: segment, where, how far out


@dataclass
class Bounds:
    """What the sweep checks hulls against, made once for many sweeps of one field."""

    whole: BaseGeometry  # the field
    allowed: BaseGeometry  # the field grown by the tolerance
    allowed_edges: np.ndarray
    edges: np.ndarray  # the field's own boundary edges
    #: trees of both, to check a short piece of path against the edges near it only
    trees: tuple[shapely.STRtree, shapely.STRtree] | None = None
    #: the field less a band of each width asked for (:meth:`deep`), prepared
    insets: dict[float, BaseGeometry] = field(default_factory=dict)

    @classmethod
    def of(cls, whole: BaseGeometry, local: bool = False) -> Bounds:
        """``local``: the bounds of many sweeps of short paths, each checked against the edges near it."""
        allowed = whole.buffer(TOLERANCE_M, quad_segs=16)
        shapely.prepare(allowed)
        a, e = _boundary_edges(allowed), _boundary_edges(whole)
        return cls(whole, allowed, a, e, (shapely.STRtree(a), shapely.STRtree(e)) if local else None)

    def deep(self, width: float) -> BaseGeometry:
        """Where a point is more than ``width`` from every edge of the field (a little less where the
        inset's arcs are chords), prepared."""
        if width not in self.insets:
            inset = self.whole.buffer(-width, quad_segs=16)
            shapely.prepare(inset)
            self.insets[width] = inset
        return self.insets[width]

    def near(self, hulls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The allowed region's and the field's edges near ``hulls`` (all of them without trees)."""
        if self.trees is None:
            return self.allowed_edges, self.edges
        box = shapely.box(*shapely.total_bounds(hulls)).buffer(1.0)
        a = self.allowed_edges[self.trees[0].query(box)]
        e = self.edges[self.trees[1].query(box)]
        return a, e if len(e) else self.edges


def sweep(
    segments: list[Segment],
    whole: BaseGeometry,
    params: PlanParams,
    exempt: set[int],
    bounds: Bounds | None = None,
) -> Sweep:
    """Every swept hull checked against the field's boundary through a tree of the hulls: a hull is
    outside where it crosses the boundary (grown by the tolerance) or, crossing nothing, where one of its
    corners is outside; the clearance is the nearest hull to any boundary edge. Hulls are chords of the
    body's turning: on the tightest curve (5 degrees between poses) they fall short of the arc by under
    5 mm. Without an outline the deck's disc is swept exactly, as the planner's constraint does."""
    if params.footprint is None:
        return _deck_sweep(segments, whole, params, exempt)
    poses, owner = body_poses(segments, params.reference_offset_m, exempt)
    if len(poses) < 2:
        return Sweep(0, math.inf, None)
    pts = outline(params)
    bounds = bounds or Bounds.of(whole)
    near = _near_edges(poses, pts, params.reference_offset_m, bounds)
    result = _hull_check(poses, owner, pts, bounds, near)
    if near is not None and result.worst is None and result.clearance_m > DEEP_CLEARANCE_M:
        # nothing came near the edge: the clearance is that of a hull left out, so all are checked
        result = _hull_check(poses, owner, pts, bounds, None)
    return result


def fits(
    segments: list[Segment], whole: BaseGeometry, params: PlanParams, bounds: Bounds | None = None
) -> bool:
    """Whether the body swept along ``segments`` stays in the field: :func:`sweep` without its figures
    (the clearance and the worst place), as a planner asks of a candidate manoeuvre."""
    if params.footprint is None:
        return _deck_sweep(segments, whole, params, set()).worst is None
    poses, _ = body_poses(segments, params.reference_offset_m, set())
    if len(poses) < 2:
        return True
    pts = outline(params)
    bounds = bounds or Bounds.of(whole)
    hulls, _ = swept_hulls(poses, pts, _near_edges(poses, pts, params.reference_offset_m, bounds))
    return not len(hulls) or not len(_outside(hulls, bounds))


def _outside(hulls: np.ndarray, bounds: Bounds, tree: shapely.STRtree | None = None) -> np.ndarray:
    """Indices of the hulls that leave the allowed region: crossing its boundary, or (crossing nothing)
    with a corner outside it."""
    allowed = bounds.allowed
    allowed_edges, _ = bounds.near(hulls)
    tree = tree or shapely.STRtree(hulls)
    crossing = tree.query(allowed_edges, predicate="intersects")[1]
    corner = shapely.get_coordinates(shapely.get_exterior_ring(hulls))[
        np.cumsum(np.concatenate(([0], shapely.get_num_coordinates(shapely.get_exterior_ring(hulls))[:-1])))
    ]
    away = ~shapely.contains_xy(allowed, corner[:, 0], corner[:, 1])
    return np.union1d(np.unique(crossing), np.nonzero(away)[0]).astype(int)


#: a route of at least this many segments is swept in pieces, shared with the planner's worker
SHARED_SWEEP_SEGMENTS = 300
SWEEP_PIECES = 8


def shared_sweep(segments: list[Segment], whole: BaseGeometry, params: PlanParams, exempt: set[int]) -> Sweep:
    """:func:`sweep` of a long route, in pieces that begin where a reverse leg does (the body's poses on
    it are found from its end, so a piece is swept alone as it is in the route), half of them in the
    planner's worker (:func:`parallel.shared_map`); the same figures as one sweep."""
    long = params.footprint is not None and len(segments) >= SHARED_SWEEP_SEGMENTS
    cuts = _piece_starts(segments, exempt) if long else [0]  # the deck alone is swept at once
    if len(cuts) < 2:
        return sweep(segments, whole, params, exempt)
    pieces = [
        (a, segments[a:b], {i - a for i in exempt if a <= i < b})
        for a, b in itertools.pairwise([*cuts, len(segments)])
    ]
    parts = parallel.shared_map(
        pieces, lambda ps: _sweep_pieces(whole, params, ps), _sweep_pieces, (whole, params), 2, 1
    )
    worst, depth = None, -math.inf
    for (a, _, _), part in zip(pieces, parts, strict=True):
        if part.worst is not None and part.worst[2] > depth:
            k, at, depth = part.worst
            worst = (k + a, at, depth)
    return Sweep(sum(p.violations for p in parts), min(p.clearance_m for p in parts), worst)


def _sweep_pieces(
    whole: BaseGeometry, params: PlanParams, pieces: Sequence[tuple[int, list[Segment], set[int]]]
) -> list[Sweep]:
    bounds = Bounds.of(whole)
    return [sweep(segs, whole, params, ex, bounds) for _, segs, ex in pieces]


def _piece_starts(segments: list[Segment], exempt: set[int]) -> list[int]:
    """0 and up to :data:`SWEEP_PIECES` - 1 indices, evenly spread, where a reverse leg begins."""

    def drives(i: int) -> bool:
        return i not in exempt and len(segments[i].coords) > 1

    starts = [
        i
        for i in range(1, len(segments))
        if drives(i)
        and segments[i].direction == "reverse"
        and not (drives(i - 1) and segments[i - 1].direction == "reverse")
    ]
    if not starts:
        return [0]
    want = np.linspace(0, len(segments), SWEEP_PIECES + 1)[1:-1]
    picked = sorted({starts[int(np.argmin(np.abs(np.asarray(starts) - w)))] for w in want})
    return [0, *picked]


def _hull_check(
    poses: np.ndarray, owner: np.ndarray, pts: np.ndarray, bounds: Bounds, near: np.ndarray | None
) -> Sweep:
    """:func:`sweep`'s checks of the hulls between consecutive ``poses`` (those ``near`` marks)."""
    hulls, first = swept_hulls(poses, pts, near)
    if not len(hulls):
        return Sweep(0, math.inf, None)
    seg_of = owner[first]
    allowed = bounds.allowed
    _, edges = bounds.near(hulls)
    tree = shapely.STRtree(hulls)
    bad = _outside(hulls, bounds, tree)
    _, dist = tree.query_nearest(edges, return_distance=True)
    clearance = 0.0 if len(bad) else float(dist.min()) if len(dist) else math.inf
    worst = None
    if len(bad):
        outs = shapely.difference(hulls[bad], allowed)
        depths = np.array(
            [float(shapely.distance(allowed, shapely.points(shapely.get_coordinates(o))).max()) for o in outs]
        )
        k = int(np.argmax(depths))
        c = outs[k].centroid if not outs[k].is_empty else hulls[bad[k]].centroid
        worst = (int(seg_of[bad[k]]), (c.x, c.y), float(depths[k]))
    return Sweep(len(set(seg_of[bad].tolist())), clearance, worst)


def _near_edges(poses: np.ndarray, pts: np.ndarray, d: float, bounds: Bounds) -> np.ndarray | None:
    """Which pairs of consecutive poses (by the first) the body may sweep near the field's edge: all
    but those whose cutter points lie at most :data:`DEEP_STEP_M` apart and both deeper in the field than
    the body reaches from its cutter, plus :data:`DEEP_STEP_M` and the slack of the inset's chords (the
    hull of two outlines lies within that reach of the chord between their cutters, so it cannot reach
    the edge). None when there is nothing deep to leave out."""
    rho = float(np.hypot(pts[:, 0] - d, pts[:, 1]).max())
    deep = bounds.deep(round(rho + DEEP_STEP_M + DEEP_CLEARANCE_M, 3))
    x0, y0, x1, y1 = shapely.bounds(deep)
    if not np.isfinite(x0):
        return None
    cx = poses[:, 0] + d * np.cos(poses[:, 2])
    cy = poses[:, 1] + d * np.sin(poses[:, 2])
    box = (cx > x0) & (cx < x1) & (cy > y0) & (cy < y1)  # NaN rows (between legs) are never inside
    inside = np.zeros(len(poses), dtype=bool)
    inside[box] = shapely.contains_xy(deep, cx[box], cy[box])
    step = np.hypot(np.diff(cx), np.diff(cy))
    skip = inside[:-1] & inside[1:] & (step <= DEEP_STEP_M)
    return ~skip if skip.any() else None


def _deck_sweep(segments: list[Segment], whole: BaseGeometry, params: PlanParams, exempt: set[int]) -> Sweep:
    keep = [i for i, s in enumerate(segments) if i not in exempt and len(s.coords) > 1]
    if not keep:
        return Sweep(0, math.inf, None)
    lines = np.array([shapely.linestrings(segments[i].coords) for i in keep], dtype=object)
    w2 = params.cut_width_m / 2
    allowed = whole.buffer(-(w2 - TOLERANCE_M), quad_segs=64)
    shapely.prepare(allowed)
    bad = np.nonzero(~shapely.contains(allowed, lines))[0]
    _, dist = shapely.STRtree(lines).query_nearest(_boundary_edges(whole), return_distance=True)
    clearance = 0.0 if len(bad) else max(0.0, float(dist.min()) - w2)
    worst = None
    if len(bad):
        k = int(bad[0])
        out = shapely.buffer(lines[k], w2).difference(whole)
        c = out.centroid if not out.is_empty else lines[k].centroid
        depth = (
            float(shapely.distance(whole, shapely.points(shapely.get_coordinates(out))).max())
            if not out.is_empty
            else 0.0
        )
        worst = (keep[k], (c.x, c.y), depth)
    return Sweep(len(bad), clearance, worst)


def _boundary_edges(geom: BaseGeometry) -> np.ndarray:
    rings = []
    for poly in polygons_of(geom):
        rings.append(np.asarray(poly.exterior.coords))
        rings.extend(np.asarray(h.coords) for h in poly.interiors)
    starts = np.vstack([r[:-1] for r in rings])
    ends = np.vstack([r[1:] for r in rings])
    return np.asarray(shapely.linestrings(np.stack([starts, ends], axis=1)))


def unmowed_regions(
    segments: list[Segment],
    whole: BaseGeometry,
    params: PlanParams,
    room: Region,
    known: list[dict[str, Any]] | None = None,
    left: BaseGeometry | None = None,
    whole_left: bool = False,
) -> tuple[float, list[dict[str, Any]]]:
    """Missed fraction of the whole field and its unmowed pieces, largest first, each with a reason: the
    body's (behind a narrow gap, along the edge), else the one the planner's cleanup stage gave a piece of
    ``known`` (its ``unmowed_regions``) inside it. ``left``: what of ``room`` the segments leave uncut,
    if the planner has swept them already (``whole_left``: of the whole field, edge passes included)."""
    w = params.cut_width_m
    if left is not None:
        # the planner's own sweep of the planned region; the cutter never leaves that region, so the
        # rest of the field (the band the body's margin takes off) is uncut as well
        missed = left if room.margin <= 0 or whole_left else shapely.union(left, whole.difference(room.geom))
        covered_area = whole.area - float(missed.area)
    else:
        lines = [shapely.linestrings(s.coords) for s in segments if s.cutting and len(s.coords) > 1]
        strips = shapely.buffer(np.array(lines, dtype=object), w / 2, cap_style="flat", join_style="round")
        cut = shapely.union_all(strips) if lines else Polygon()
        # the difference with the cut itself: the cut clipped to the field first would leave cracks of no
        # width along the boundary that join separate pieces
        missed = whole.difference(cut)
        covered_area = whole.area - float(missed.area)
    fraction = max(0.0, 1.0 - covered_area / whole.area) if whole.area > 0 else 0.0
    pieces = sorted((g for g in polygons_of(apart(missed)) if g.area >= MIN_REGION_M2), key=lambda g: -g.area)
    cut_off = shapely.union_all(room.cut_off).buffer(room.margin + w) if room.cut_off else None
    band = whole.difference(whole.buffer(-(room.margin + TOLERANCE_M))) if room.margin > 0 else None
    keep = room.margin + w / 2
    reach = reach_band(whole, params, outline(params)) if whole_left else None
    over = Body.of(outline(params), params.reference_offset_m) if whole_left else None
    known = known or []
    at = np.array([r["at"] for r in known], dtype=float).reshape(-1, 2)
    out = []
    for g in pieces[:MAX_REGIONS]:
        if cut_off is not None and g.intersection(cut_off).area > 0.5 * g.area:
            reason = (
                f"behind a gap narrower than the mower: the cutter keeps {keep:.2f} m from every edge so "
                "that the body stays inside, and cannot pass"
            )
        elif reach is not None and over is not None and g.intersection(reach).area > 0.5 * g.area:
            reason = (
                f"along the edge, out of the cutter's reach: the body is {over.side(w):.2f} m wider than "
                "the deck on each side, so even a pass along the edge keeps the cutter that far from it"
            )
        elif over is not None and band is not None and g.intersection(band).area > 0.5 * g.area:
            reason = (
                "in a corner or along a short or curved edge: no straight pass fits there with the body "
                f"inside (it reaches {over.ahead:.2f} m ahead of the deck and {over.behind:.2f} m behind "
                f"it), and turning the cutter keeps {keep:.2f} m from the edge"
            )
        elif band is not None and g.intersection(band).area > 0.5 * g.area:
            reason = f"along the edge: the cutter keeps {keep:.2f} m from it so that the body stays inside"
        else:
            inside = np.nonzero(shapely.contains_xy(g.buffer(TOLERANCE_M), at[:, 0], at[:, 1]))[0]
            generic = "not reached by the pattern (corners, line changes, narrow ends)"
            reason = known[inside[0]]["reason"] if len(inside) else generic
        c = g.representative_point()
        out.append({"area_m2": round(g.area, 3), "reason": reason, "at": [round(c.x, 2), round(c.y, 2)]})
    return fraction, out


def fitted(
    whole: BaseGeometry,
    params: PlanParams,
    plan_deck: Callable[[BaseGeometry, PlanParams], Plan],
    shared: BaseGeometry | None = None,
) -> Plan:
    """Plans with ``plan_deck`` in the field less the body's margin until the body sweep passes; the
    plan's stats gain the sweep's figures. Raises :class:`PlanningError` naming the place where the body
    would still leave the field."""
    t0 = time.perf_counter()
    margin = body_margin(params)
    for attempt in range(1, MAX_ATTEMPTS + 1):
        room = planning_region(whole, margin, params.cut_width_m)
        plan = plan_deck(room.geom, params)
        t_sweep = time.perf_counter()
        result = shared_sweep(plan.segments, whole, params, set(plan.exempt))
        t_sweep = time.perf_counter() - t_sweep
        if result.worst is None:
            break
        k, (x, y), depth = result.worst
        if attempt == MAX_ATTEMPTS:
            raise PlanningError(
                f"the mower's body would leave the field or enter an exclusion zone by {depth:.2f} m near "
                f"({x:.1f}, {y:.1f}) m of the field's frame, on segment {k} ({plan.segments[k].kind})"
            )
        margin += depth + MARGIN_STEP_M
    t_edges = time.perf_counter()
    before = list(plan.segments)
    edges = with_edge_passes(plan, whole, params, room, shared)
    plan.stats["edge_pass_seconds"] = time.perf_counter() - t_edges
    if edges:
        t_sweep = time.perf_counter()
        result = final_sweep(before, result, plan, whole, params)
        t_sweep = time.perf_counter() - t_sweep
    plan.stats.update(finish(plan, whole, params, room, result, edges))
    plan.stats["body_sweep_seconds"] = t_sweep
    plan.stats["footprint_attempts"] = attempt
    plan.stats["exempt_segments"] = list(plan.exempt)  # transits between parts, outside the field by design
    plan.stats["planning_seconds"] = time.perf_counter() - t0
    return plan


def final_sweep(
    before: list[Segment], result: Sweep, plan: Plan, whole: BaseGeometry, params: PlanParams
) -> Sweep:
    """The sweep's figures of the final route: ``result`` (of the route ``before`` the edge passes) with
    the sweep of what was added, from the last segment kept as it was; the whole route swept again if an
    earlier one was replaced."""
    same = 0
    while same < min(len(before), len(plan.segments)) and plan.segments[same] is before[same]:
        same += 1
    if same < len(before) or same == 0:
        return shared_sweep(plan.segments, whole, params, set(plan.exempt))
    tail = shared_sweep(
        plan.segments[same - 1 :], whole, params, {i - same + 1 for i in plan.exempt if i >= same - 1}
    )
    worst = result.worst
    if tail.worst is not None:
        k, at, depth = tail.worst
        worst = (k + same - 1, at, depth)
    return Sweep(result.violations + tail.violations, min(result.clearance_m, tail.clearance_m), worst)


def with_edge_passes(
    plan: Plan, whole: BaseGeometry, params: PlanParams, room: Region, shared: BaseGeometry | None = None
) -> int | None:
    """Edge passes (:mod:`.edges`) appended to ``plan`` over the band its body margin leaves along the
    edges, except in ``shared`` (ground another mower's plan covers: its band is that plan's to mow, and a
    pass there would bring the two mowers together); ``plan.uncut`` becomes what of the whole field is
    left. The number of passes, or None when the body does not reach beyond what the deck alone needs."""
    if params.footprint is None or room.margin <= TOLERANCE_M or not plan.segments:
        return None
    left = (
        plan.uncut if plan.uncut is not None else metrics.uncut(plan.segments, room.geom, params.cut_width_m)
    )
    left = shapely.union(left, whole.difference(room.geom))
    theirs = None
    if shared is not None and not shared.is_empty:
        theirs, left = left.intersection(shared), left.difference(shared)

    first = len(plan.segments)
    segments, left, added = edge_passes(
        plan.segments,
        whole,
        room.geom,
        params,
        outline(params),
        room.margin,
        left,
        body_check(whole, params),
        shareable=True,
    )
    plan.segments, plan.uncut = segments, left if theirs is None else shapely.union(left, theirs)
    if added and plan.stats.get("cleanup_from_seq") is None:
        plan.stats["cleanup_from_seq"] = first  # driven like the cleanup passes
    if added:
        _limit_reverse(plan, room, params)
        plan.stats.update(route_figures(plan.segments, params))  # of the route with its edge passes
    return added


def body_check(whole: BaseGeometry, params: PlanParams) -> Callable[[list[Segment]], bool]:
    """:func:`fits` for many short manoeuvres in ``whole``, each checked against the edges near it."""
    bounds = Bounds.of(whole, local=True)

    def body_ok(segments: list[Segment]) -> bool:
        return fits(segments, whole, params, bounds)

    return body_ok


def _limit_reverse(plan: Plan, room: Region, params: PlanParams) -> None:
    """The reverse runs of the route with its edge passes kept to the limit (:mod:`.reverse`), joined
    in the planned region (where the body stays inside in any pose), the plan's indices remapped."""
    roads = [s.coords for s in plan.segments if s.kind == "headland" and len(s.coords) > 3]
    count = len(plan.segments)
    plan.segments, mapping = limit_reverse_runs(
        plan.segments,
        lambda: routers_for(room.geom, params.cut_width_m, params.turn_radius, roads, MAX_REVERSE_RUN_M),
    )
    if len(plan.segments) == count and all(m == [i] for i, m in enumerate(mapping)):
        return
    plan.exempt = remap(plan.exempt, mapping)
    stats = plan.stats
    stats["corner_detour_seqs"] = remap(stats.get("corner_detour_seqs") or [], mapping)
    if stats.get("cleanup_from_seq") is not None:
        start = stats["cleanup_from_seq"]
        stats["cleanup_from_seq"] = min(remap(range(start, count), mapping), default=len(plan.segments))


def finish(
    plan: Plan,
    whole: BaseGeometry,
    params: PlanParams,
    room: Region,
    result: Sweep,
    edges: int | None = None,
) -> dict[str, Any]:
    """The sweep's figures, the hard constraints and the missed area of the whole field, as stats;
    ``edges``: the number of edge passes (then ``plan.uncut`` is what of the whole field is left)."""
    # with edge passes the deck leaves the planned region (the body is checked by the sweep)
    constraints = metrics.check_constraints(
        plan.segments,
        room.geom if edges is None else whole,
        params.cut_width_m,
        params.turn_radius,
        plan.exempt,
    )
    fraction, regions = unmowed_regions(
        plan.segments,
        whole,
        params,
        room,
        plan.stats.get("unmowed_regions"),
        plan.uncut,
        whole_left=edges is not None,
    )
    return {
        "edge_passes": edges or 0,
        "violations": result.violations,
        "body_clearance_m": round(result.clearance_m, 4) if math.isfinite(result.clearance_m) else None,
        "body_margin_m": round(room.margin, 4),
        "constraints": constraints,
        "field_area_m2": float(whole.area),
        "predicted_missed_fraction": fraction,
        "missed_area_m2": fraction * whole.area,
        "unmowed_regions": regions,
    }
