"""The planner: runs the stages on each part of a field, and the search over patterns and angles.

:func:`plan_field` checks the field (:mod:`.validate`) and keeps the whole vehicle inside it
(:mod:`.footprint`) around :func:`plan_deck`, which

1. ranks the candidate swath angles of each pattern by a cheap estimate (:mod:`.angle`);
2. plans the short list in full (:func:`plan_once`; a large field's second angle in a worker,
   :mod:`.parallel`) and sweeps the best one's coverage (:mod:`.metrics`);
3. compares the options by :mod:`.objective`, the winner again with a swath angle per large cell;
4. adds detours into corners and cleanup passes over what is left uncut (:mod:`.detours`,
   :mod:`.cleanup`) and the plan's figures.

One part of the field (a connected polygon, in its swath frame: eq. (4), :mod:`.geometry`) goes through
headland loops (:mod:`.headland`) -> swath lines, eqs. (5)-(6) (:mod:`.swaths`) -> cells
(:mod:`.decompose`), large cells of a non-convex part re-angled -> the pattern per cell
(:mod:`.patterns`, :mod:`.turns`) -> the route: cell order and transits (:mod:`.route`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from backend.planning import footprint, metrics, parallel
from backend.planning.angle import angle_cost, candidate_angles, estimate, rank_angles, shortlist
from backend.planning.cleanup import clean_up, cleaner_for
from backend.planning.decompose import Cell, Swath, build_cells, clip_to_safe
from backend.planning.detours import with_detours
from backend.planning.figures import route_figures
from backend.planning.geometry import SwathFrame
from backend.planning.headland import headland_loops, inner_region, polygons_of, safe_region
from backend.planning.objective import GOOD_ENOUGH_MISSED, angle_score, plan_score
from backend.planning.patterns import CellPath, Checker, Mirror, boustrophedon, round_trip
from backend.planning.reverse import (
    MAX_REVERSE_RUN_M,
    limit_reverse_runs,
    remap,
    routers_for,
)
from backend.planning.route import PartRoute, Router, cell_start_pose, part_hop
from backend.planning.swaths import boundary_edges, line_intervals, line_positions, need_intervals
from backend.planning.turns import Pose, s_curve_length
from backend.planning.types import Plan, PlanningError, PlanParams, Segment
from backend.planning.validate import check_field

SWATH_OVERLAP = 0.1  # of W, between the swaths' ends and the innermost headland pass
SEAM_OVERLAP = 0.25  # of W: how far a re-angled cell's swaths reach over its seam with the next cell
REANGLE_SHARE = 0.15  # cells with at least this share of the swath length may get their own angle
REANGLE_GAIN = 0.03  # ... when the estimate saves at least this much
TRANSIT_ESTIMATE_S = 30.0  # what the estimate charges for one more cell (a transit)


def auto_passes(params: PlanParams, pattern: str) -> int:
    """Headland passes the line changes need, between the swath ends and the field edge."""
    w, r = params.cut_width_m, params.turn_radius
    # round trip: the wedge an S-shift leaves beside the next line lies in the shift's second half,
    # so that half must fall in the headland, and beyond it the straight backed up before a reverse
    # shift; boustrophedon: a U-turn reaches R beyond the line end
    shift = s_curve_length(w, r, params.shift_sharpness)
    reach = shift / 2 + params.reverse_lead_m if pattern == "round_trip" else r
    return max(1, math.ceil((reach + w / 2) / w - 1e-9))


@dataclass
class PartResult:
    segments: list[Segment] = field(default_factory=list)
    swaths: int = 0
    unresolved_transits: int = 0
    unreachable_swaths: int = 0
    headland_passes: int = 0
    reangled: bool = False  # some cell has (or, planned again with reangle, would have) its own angle


class _PartPlanner:
    """Plans one connected polygon in its swath frame."""

    def __init__(
        self,
        poly: Polygon,
        params: PlanParams,
        angle: float,
        pattern: str,
        passes: int,
        reangle: bool = False,
    ) -> None:
        self.p = params
        self.reangle_cells = reangle
        self.pattern = pattern
        self.frame = SwathFrame(poly.exterior.coords[0], angle)
        self.field = self.frame.geom_to_local(poly)
        self.w, self.r = params.cut_width_m, params.turn_radius
        self.safe = safe_region(self.field, self.w)
        if self.safe.is_empty:
            raise PlanningError(
                f"field is too narrow for a {self.w:g} m cutter: no point is {self.w / 2:g} m from its edges"
            )
        # what manoeuvres are checked against: the footprint may touch the edge (headland pass 0 runs at
        # exactly W/2) but stays half the 1 mm tolerance inside it
        self.allowed = self.field.buffer(-(self.w / 2 - 5e-4), quad_segs=64)
        shapely.prepare(self.allowed)
        self.passes = passes
        self.small = [self._is_small(Polygon(h)) for h in self.field.interiors]
        self.inner: BaseGeometry = self.field  # the swaths' region (:meth:`cells`)

    def ok(self, pts: np.ndarray) -> bool:
        return bool(self.allowed.contains(shapely.linestrings(pts)))

    def inside(self, pts: np.ndarray) -> bool:
        return bool(shapely.intersects_xy(self.allowed, pts[:, 0], pts[:, 1]).all())

    # -- stages -----------------------------------------------------------------------------------
    def _pass_loops(self) -> list[list[np.ndarray]]:
        """Headland loops around the boundary and the large obstacles only; a small obstacle that a loop
        would come too close to is promoted to a large one (and gets its own loops)."""
        for _ in range(3):
            large = [h for h, small in zip(self.field.interiors, self.small, strict=True) if not small]
            per_pass = headland_loops(Polygon(self.field.exterior, large), self.w, self.r, self.passes)
            near = set()
            for j, hole in enumerate(self.field.interiors):
                if self.small[j]:
                    guard = Polygon(hole).buffer(self.w / 2 + 1e-3)
                    if any(guard.intersects(shapely.LineString(c)) for pl in per_pass for c in pl):
                        near.add(j)
            if not near:
                return per_pass
            self.small = [s and j not in near for j, s in enumerate(self.small)]
        return headland_loops(self.field, self.w, self.r, self.passes)

    def loops(self) -> tuple[list[np.ndarray], dict[int, list[np.ndarray]]]:
        per_pass = self._pass_loops()
        self.passes = len(per_pass)
        holes = [Polygon(h) for h in self.field.interiors]
        boundary: list[np.ndarray] = []
        around: dict[int, list[np.ndarray]] = {}
        for pass_loops in per_pass:
            for ring in pass_loops:
                area = _signed_area(ring)
                if area > 0:
                    boundary.append(ring)
                    continue
                poly = Polygon(ring)
                inside = [j for j, h in enumerate(holes) if poly.contains(h.representative_point())]
                large = [j for j in inside if not self.small[j]]
                if inside and not large:
                    continue  # only small obstacles inside: the swaths go right up to them instead
                around.setdefault(large[0] if large else -1, []).append(ring)
        return boundary, around

    def _is_small(self, hole: Polygon) -> bool:
        """An obstacle narrower than the turning circle (a tree, a post): a loop around it would stay R
        away and leave a ring of grass, while straight swaths can pass it at W/2."""
        return math.sqrt(hole.area / math.pi) < self.r

    def cells(self, rings: Sequence[np.ndarray] = ()) -> list[Cell]:
        if self.passes > 0:
            large = [h for h, small in zip(self.field.interiors, self.small, strict=True) if not small]
            body = Polygon(self.field.exterior, large)
            inner = inner_region(body, self.w, self.passes, SWATH_OVERLAP * self.w)
            inner = inner.union(self._missed_by_loops(body, inner, rings))
            if inner.is_empty:
                return []
            xs = line_positions(inner, self.w)
        else:
            inner = self.field
            xs = line_positions(self.safe.buffer(self.w / 2), self.w)
        self.inner = inner
        sxmin, _, sxmax, _ = self.safe.bounds
        xs = np.clip(xs, sxmin + 1e-3, sxmax - 1e-3)
        need = need_intervals(boundary_edges(inner), xs, self.w)
        safe = line_intervals(boundary_edges(self.safe), xs)
        lines = [clip_to_safe(x, n, s) for x, n, s in zip(xs, need, safe, strict=True)]
        return build_cells(lines, s_curve_length(self.w, self.r, self.p.shift_sharpness))

    def _missed_by_loops(
        self, body: Polygon, inner: BaseGeometry, rings: Sequence[np.ndarray]
    ) -> BaseGeometry:
        """What neither the headland loops nor the swath region reach: a wedge or a spike narrower than
        the loops' turning circle, which the loops cut off at its mouth. Slivers narrower than 2 W (the
        grass left in the loops' rounded corners) are left out: swaths there would be a few metres long
        and each would cost a line change."""
        if not rings:
            return Polygon()
        strips = shapely.buffer(
            np.array([shapely.linestrings(r) for r in rings], dtype=object), self.w / 2, quad_segs=4
        )
        left = body.difference(shapely.union_all(strips)).difference(inner)
        return left.buffer(-self.w, quad_segs=4).buffer(self.w, quad_segs=4)

    def cover(self, cell: Cell, mirror: Mirror) -> CellPath:
        """The cell's pattern in mirror ``mirror``, in the part's frame."""
        fn: Callable[[list[Swath], Checker], CellPath]
        if self.pattern == "round_trip":
            lead, sharp = self.p.reverse_lead_m, self.p.shift_sharpness
            fn = lambda sw, ok: round_trip(sw, self.r, ok, mirror, lead, sharp)  # noqa: E731
        else:
            fn = lambda sw, ok: boustrophedon(sw, self.r, ok, mirror)  # noqa: E731
        if cell.frame is None:
            return fn(cell.swaths, self.ok)
        to_main = self._to_main(cell.frame)
        path = fn(cell.swaths, lambda pts: self.ok(to_main(pts)))
        for pc in path.builder.pieces:
            pc.coords = to_main(pc.coords)
        return path

    def _to_main(self, frame: SwathFrame) -> Callable[[np.ndarray], np.ndarray]:
        return lambda pts: self.frame.to_local(frame.to_field(np.asarray(pts)))

    # -- a swath angle per cell -----------------------------------------------------------------------
    def reangle(self, cells: list[Cell]) -> list[Cell]:
        """Give each large cell of a non-convex part its own best swath angle (an L's two arms, the
        sides of a pond), when the estimate says it saves more than :data:`REANGLE_GAIN`."""
        total = sum(c.length for c in cells)
        if total <= 0:
            return cells
        out: list[Cell] = []
        for cell in cells:
            if cell.length < REANGLE_SHARE * total or len(cell.swaths) < 3:
                out.append(cell)
                continue
            whole = len(cells) > 1 and self._reangled(cell)  # a single cell has the part's best angle
            out.extend(self._split_reangled(cell) or whole or [cell])
        return out

    def _best_angle(self, poly: BaseGeometry) -> tuple[float, float]:
        edges = boundary_edges(poly)
        return min(
            (angle_cost(edges, float(a), self.p, self.pattern), float(a)) for a in candidate_angles(poly)
        )

    def _split_reangled(self, cell: Cell) -> list[Cell] | None:
        """The paper's split at angles over 180 degrees: cut the cell where its line ends jump (a reflex
        corner) and give each piece its best angle, if the estimate says that pays for the extra transit."""
        jump = max(8 * self.w, 2 * s_curve_length(self.w, self.r, self.p.shift_sharpness))
        sw = cell.swaths
        cuts = [
            k
            for k in range(1, len(sw))
            if abs(sw[k].a - sw[k - 1].a) > jump or abs(sw[k].b - sw[k - 1].b) > jump
        ]
        if not cuts:
            return None
        pieces = [sw[i:j] for i, j in zip([0, *cuts], [*cuts, len(sw)], strict=True)]
        whole = self._cell_polygon(sw)
        here = angle_cost(boundary_edges(whole), self.frame.angle_deg, self.p, self.pattern)
        plan, total = [], TRANSIT_ESTIMATE_S * (len(pieces) - 1)
        for piece in pieces:
            poly = self._cell_polygon(piece)
            cost, angle = self._best_angle(poly)
            total += cost
            plan.append((poly, angle))
        if total > (1 - REANGLE_GAIN) * here:
            return None
        out: list[Cell] = []
        for poly, angle in plan:
            out.extend(self._cells_at(poly, angle) or [])
        return out or None

    def _reangled(self, cell: Cell) -> list[Cell] | None:
        poly = self._cell_polygon(cell.swaths)
        edges = boundary_edges(poly)
        if not len(edges):
            return None
        here = angle_cost(edges, self.frame.angle_deg, self.p, self.pattern)
        cost, angle = self._best_angle(poly)
        if cost > (1 - REANGLE_GAIN) * here:
            return None
        return self._cells_at(poly, angle)

    def _cell_polygon(self, swaths: list[Swath]) -> BaseGeometry:
        """The ground a run of swaths covers, in the field frame."""
        half = self.w / 2
        boxes = [shapely.box(s.x - half, s.a, s.x + half, s.b) for s in swaths]
        return self.frame.geom_to_field(shapely.union_all(boxes).buffer(0))

    def _cells_at(self, poly: BaseGeometry, angle: float) -> list[Cell] | None:
        """Cells covering ``poly`` (field frame) with swaths at ``angle``, reaching
        :data:`SEAM_OVERLAP` beyond its seams with the cells next to it: swath ends laid at another
        angle along a shared edge would otherwise meet it only to the millimetre, and the strip between
        the two patterns be left uncut wherever they miss."""
        frame = SwathFrame(self.frame.to_field(np.asarray(self.field.exterior.coords[0])), angle)
        # grown over the seams only: not out of the swaths' region, where one more line could fit
        grown = poly.buffer(SEAM_OVERLAP * self.w, quad_segs=2, join_style="mitre")
        poly = grown.intersection(self.frame.geom_to_field(self.inner.buffer(1e-6)))
        local = frame.geom_to_local(poly)
        safe = frame.geom_to_local(self.frame.geom_to_field(self.safe))
        xs = line_positions(local, self.w)
        sxmin, _, sxmax, _ = safe.bounds
        xs = np.clip(xs, sxmin + 1e-3, sxmax - 1e-3)
        need = need_intervals(boundary_edges(local), xs, self.w)
        safe_iv = line_intervals(boundary_edges(safe), xs)
        lines = [clip_to_safe(x, n, sv) for x, n, sv in zip(xs, need, safe_iv, strict=True)]
        cells = build_cells(lines, s_curve_length(self.w, self.r, self.p.shift_sharpness))
        for c in cells:
            c.frame = frame
        return cells or None

    def _cell_start(self, cell: Cell, m: Mirror) -> Pose:
        start = cell_start_pose(cell, m)
        if cell.frame is None:
            return start
        x, y, h = start
        a, b = self._to_main(cell.frame)(np.array([[x, y], [x + math.cos(h), y + math.sin(h)]]))
        return Pose(float(a[0]), float(a[1]), math.atan2(b[1] - a[1], b[0] - a[0]))

    # -- assembling -------------------------------------------------------------------------------
    def run(self) -> PartResult:
        boundary, around = self.loops()
        cells = self.cells(boundary + [r for g in around.values() for r in g])
        regrouped = self.reangle(cells) if self.p.per_cell_angles else cells
        reangled = any(c.frame is not None for c in regrouped)
        if self.reangle_cells:
            cells = regrouped
        roads = (boundary[-1:] if boundary else []) + [g[-1] for g in around.values()]
        router = Router(self.ok, self.r, roads, inside=self.inside)
        route = PartRoute(router, self.ok, self.w, self.pattern, self.cover, self._cell_start)
        pieces = route.drive(cells, list(around.values()), boundary)
        segs = [Segment(self.frame.to_field(pc.coords), pc.kind, pc.direction, pc.cutting) for pc in pieces]
        return PartResult(
            segments=segs,
            swaths=sum(1 for s in segs if s.kind == "swath"),
            unresolved_transits=route.unresolved_transits,
            unreachable_swaths=route.unreachable_swaths,
            headland_passes=self.passes,
            reangled=reangled,
        )


def _signed_area(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1]))


@dataclass(frozen=True)
class FieldPlan:
    """Every part of a field planned with one pattern, angle and number of passes (:func:`plan_once`)."""

    segments: list[Segment]
    exempt: list[int]  # the hops between parts, which leave the field
    swaths: int
    unresolved_transits: int
    headland_passes: int  # the fewest any part could drive
    unreachable_swaths: int
    reangled: bool  # some cell has (or, planned again with reangle, would have) its own angle


@dataclass(frozen=True)
class Candidate:
    """A planned option with its coverage sweep, as :func:`plan_deck` compares them."""

    pattern: str
    angle: float
    plan: FieldPlan
    missed_fraction: float
    sweep_seconds: float
    uncut: BaseGeometry


def plan_once(
    field: BaseGeometry, params: PlanParams, pattern: str, angle: float, passes: int, reangle: bool = False
) -> FieldPlan:
    """Plan every part of the field with one pattern, angle and number of passes (no search);
    ``reangle`` gives large cells of a non-convex part their own best angle."""
    segments: list[Segment] = []
    exempt: list[int] = []
    swaths = unresolved = unreachable = 0
    used_passes = passes
    reangled = False
    for poly in sorted(polygons_of(field), key=lambda g: -g.area):
        part = _PartPlanner(poly, params, angle, pattern, passes, reangle).run()
        reangled |= part.reangled
        if not part.segments:
            continue
        if segments:
            exempt.append(len(segments))  # the hop to the next part leaves the field
            segments.append(part_hop(segments, part.segments, params.turn_radius))
        segments.extend(part.segments)
        swaths += part.swaths
        unresolved += part.unresolved_transits
        unreachable += part.unreachable_swaths
        used_passes = min(used_passes, part.headland_passes)
    return FieldPlan(segments, exempt, swaths, unresolved, used_passes, unreachable, reangled)


def plan_field(polygon: BaseGeometry, params: PlanParams, shared: BaseGeometry | None = None) -> Plan:
    """Plan a coverage path for ``polygon`` (local metres; holes are exclusion zones) whose whole
    vehicle, body and wheels, not only its deck, stays in the field (:mod:`.footprint`). ``shared``: ground
    of the polygon that another mower's plan also covers (a fleet region's overlap with its neighbour),
    which gets no edge passes of this plan."""
    return footprint.fitted(check_field(polygon), params, plan_deck, shared)


def plan_deck(field_geom: BaseGeometry, params: PlanParams) -> Plan:
    """Plan the deck's path in ``field_geom`` (the field less the body's margin)."""
    t0 = time.perf_counter()
    w = params.cut_width_m
    if field_geom.buffer(-w / 2).is_empty:
        raise PlanningError(
            f"field is too narrow for a {w:g} m cutter: nowhere is the mower {w / 2:g} m from every edge"
        )
    patterns = ["round_trip", "boustrophedon"] if params.pattern == "auto" else [params.pattern]
    passes_for = {
        p: params.headland_passes if params.headland_passes is not None else auto_passes(params, p)
        for p in patterns
    }
    best = _best_candidate(field_geom, params, _options(field_geom, params, patterns, passes_for), passes_for)
    if best is not None and best.plan.reangled:
        best = _with_cell_angles(best, field_geom, params, passes_for[best.pattern])
    if best is None:
        raise PlanningError(
            f"field ({field_geom.area:.1f} m2) is too small to mow with a {w:g} m cutter and a "
            f"{params.min_turn_radius_m:g} m turning radius"
        )
    chosen = best.plan
    missed, left = best.missed_fraction, best.uncut
    segments, unresolved, unreachable = chosen.segments, chosen.unresolved_transits, chosen.unreachable_swaths
    if unresolved or (unreachable and missed > 0.5):
        raise PlanningError(
            f"field is too small or too narrow for a mower turning on {params.min_turn_radius_m:g} m: "
            f"{unresolved} part(s) of it cannot be reached without leaving the field"
        )
    t_clean = time.perf_counter()
    # the same roads (the headland loops, before detours cut the last in pieces) for both stages
    cleaner = cleaner_for(segments, field_geom, w, params.turn_radius)
    segments, left, detours = with_detours(segments, cleaner, left)
    cleaned = clean_up(segments, field_geom, w, params.turn_radius, left, cleaner)
    cleanup_from = len(segments) if cleaned.passes else None
    if cleaned.passes:
        segments = cleaned.segments
        missed = cleaned.missed_area_m2 / field_geom.area
    exempt = chosen.exempt
    # consecutive reverse manoeuvres keep to the limit together (:mod:`.reverse`)
    count = len(segments)
    segments, mapping = limit_reverse_runs(
        segments, lambda: routers_for(field_geom, w, params.turn_radius, cleaner.roads, MAX_REVERSE_RUN_M)
    )
    exempt, detours = remap(exempt, mapping), remap(detours, mapping)
    if cleanup_from is not None:
        cleanup_from = min(remap(range(cleanup_from, count), mapping), default=len(segments))
    t_clean = time.perf_counter() - t_clean
    stats = _stats(best, segments, missed, field_geom, params)
    stats.update(
        {
            "cleanup_passes": cleaned.passes,
            # detours from the last headland pass into corners (their segments are driven like cleanup passes)
            "corner_detour_passes": sum(1 for i in detours if segments[i].cutting),
            "corner_detour_seqs": detours,
            "cleanup_from_seq": cleanup_from,
            "cleanup_seconds": t_clean,
            "unmowed_regions": cleaned.unmowed_regions,
        }
    )
    stats["planning_seconds"] = time.perf_counter() - t0
    return Plan(segments, stats, exempt=exempt, uncut=cleaned.left)


def _options(
    field_geom: BaseGeometry, params: PlanParams, patterns: Sequence[str], passes_for: dict[str, int]
) -> list[tuple[float, str, list[float]]]:
    """(estimated score, pattern, angles to plan in full) for each pattern, the most promising first: the
    given angle, or a short list of the best-ranked ones when the planner searches for it."""
    if params.angle_deg is None:
        ranked = rank_angles(field_geom, params, patterns, min(passes_for.values()))
        region = max(polygons_of(field_geom), key=lambda g: g.area)
        return sorted((ranked[p][0][0], p, shortlist(ranked[p], region)) for p in patterns)
    est = {p: estimate(field_geom, params, p, passes_for[p], params.angle_deg) for p in patterns}
    return sorted((est[p], p, [params.angle_deg]) for p in patterns)


def _best_candidate(
    field_geom: BaseGeometry,
    params: PlanParams,
    options: list[tuple[float, str, list[float]]],
    passes_for: dict[str, int],
) -> Candidate | None:
    """The best-scoring plan over the options' patterns and angles (``None`` if none plans at all)."""
    best = None
    for _, pattern, angles in options:
        # a short list of angles, each planned in full; the coverage sweep runs only for the winner
        planned = parallel.plan_angles(field_geom, params, pattern, angles, passes_for[pattern], plan_once)
        planned = [(a, r) for a, r in planned if r.segments]
        if not planned:
            continue
        angle, result = min(
            planned, key=lambda ar: angle_score(ar[1].segments, ar[1].unresolved_transits, params)
        )
        cand = _candidate(pattern, angle, result, field_geom, params.cut_width_m)
        if best is None or _score(cand, params, field_geom) < _score(best, params, field_geom):
            best = cand
        # the cheap estimate picked this pattern first; plan the other only if this one disappoints
        if not cand.plan.unresolved_transits and cand.missed_fraction < GOOD_ENOUGH_MISSED:
            break
    return best


def _with_cell_angles(
    best: Candidate, field_geom: BaseGeometry, params: PlanParams, passes: int
) -> Candidate:
    """The winner again with a swath angle per large cell (L and U arms), kept if it does better."""
    pattern, angle = best.pattern, best.angle
    result = plan_once(field_geom, params, pattern, angle, passes, reangle=True)
    if result.segments:
        cand = _candidate(pattern, angle, result, field_geom, params.cut_width_m)
        if _score(cand, params, field_geom) < _score(best, params, field_geom):
            return cand
    return best


def _stats(
    best: Candidate, segments: list[Segment], missed: float, field_geom: BaseGeometry, params: PlanParams
) -> dict[str, Any]:
    """The figures of the chosen plan whose path is ``segments`` (before its cleanup figures)."""
    chosen = best.plan
    return {
        "pattern": best.pattern,
        "angle_deg": round(float(best.angle) % 180.0, 6),
        "headland_passes": chosen.headland_passes,
        "field_area_m2": float(field_geom.area),
        **route_figures(segments, params),
        "swaths": chosen.swaths,
        "unresolved_transits": chosen.unresolved_transits,
        "unreachable_swaths": chosen.unreachable_swaths,
        "predicted_missed_fraction": missed,
        "missed_area_m2": missed * field_geom.area,
        "cut_width_m": params.cut_width_m,
        "min_turn_radius_m": params.min_turn_radius_m,
        "planned_turn_radius_m": params.turn_radius,
        "sweep_seconds": best.sweep_seconds,
    }


def _candidate(pattern: str, angle: float, plan: FieldPlan, field_geom: BaseGeometry, w: float) -> Candidate:
    """A planned option with its coverage sweep, as :func:`plan_deck` compares them."""
    t_sweep = time.perf_counter()
    left = metrics.uncut(plan.segments, field_geom, w)
    missed = left.area / field_geom.area if field_geom.area > 0 else 0.0
    return Candidate(pattern, angle, plan, missed, time.perf_counter() - t_sweep, left)


def _score(cand: Candidate, params: PlanParams, field_geom: BaseGeometry) -> float:
    """:func:`.objective.plan_score` of a candidate."""
    plan = cand.plan
    return plan_score(plan.segments, plan.unresolved_transits, cand.missed_fraction, field_geom.area, params)


__all__ = ["plan_field", "plan_once"]
