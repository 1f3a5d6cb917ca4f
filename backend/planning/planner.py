"""The planning pipeline: field polygon in local metres -> ordered, drivable coverage path.

Stages (each a module of its own): validate -> swath angle (:mod:`angle`) -> swath frame, eq. (4)
(:mod:`geometry`) -> headland loops (:mod:`headland`) -> swath lines, eqs. (5)-(6) (:mod:`swaths`) ->
cells (:mod:`decompose`) -> pattern per cell (:mod:`patterns`, :mod:`turns`) -> route and transits
(:mod:`route`) -> cleanup passes over what is left uncut (:mod:`cleanup`) -> figures and constraint
checks (:mod:`metrics`).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from backend.planning import footprint, metrics, parallel
from backend.planning.angle import angle_cost, candidate_angles, estimate, rank_angles, shortlist
from backend.planning.cleanup import clean_up, cleaner_for
from backend.planning.decompose import Cell, Swath, build_cells, clip_to_safe
from backend.planning.detours import with_detours
from backend.planning.geometry import SwathFrame
from backend.planning.headland import headland_loops, inner_region, polygons_of, safe_region
from backend.planning.patterns import CellPath, Mirror, PathBuilder, boustrophedon, round_trip
from backend.planning.route import (
    Router,
    longest_edge_start,
    ring_from,
    ring_pose,
    shift_to_loop,
    straight_stations,
)
from backend.planning.swaths import boundary_edges, line_intervals, line_positions, need_intervals
from backend.planning.timing import drive_seconds
from backend.planning.turns import Manoeuvre, Pose, dubins, s_curve_length
from backend.planning.types import Plan, PlanningError, PlanParams, Segment
from backend.planning.validate import check_field

MIRRORS = (Mirror(1, 1), Mirror(1, -1), Mirror(-1, 1), Mirror(-1, -1))
SWATH_OVERLAP = 0.1  # of W, between the swaths' ends and the innermost headland pass
GOOD_ENOUGH_MISSED = 0.01  # with pattern auto, a plan missing less than this is not compared further
SPLIT_UNREACHABLE = 4  # swaths
REANGLE_SHARE = 0.15  # cells with at least this share of the swath length may get their own angle
REANGLE_GAIN = 0.03  # ... when the estimate saves at least this much
TRANSIT_ESTIMATE_S = 30.0  # what the estimate charges for one more cell (a transit)
RETRACE_PIECES = 3  # pieces back along its own path where a transit looks for room to turn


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
        self._stuck_at: Pose | None = None  # a pose from which even escaping failed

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

    def cells(self, rings: list[np.ndarray] = ()) -> list[Cell]:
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
        sxmin, _, sxmax, _ = self.safe.bounds
        xs = np.clip(xs, sxmin + 1e-3, sxmax - 1e-3)
        need = need_intervals(boundary_edges(inner), xs, self.w)
        safe = line_intervals(boundary_edges(self.safe), xs)
        lines = [clip_to_safe(x, n, s) for x, n, s in zip(xs, need, safe, strict=True)]
        return build_cells(lines, s_curve_length(self.w, self.r, self.p.shift_sharpness))

    def _missed_by_loops(self, body: Polygon, inner: BaseGeometry, rings: list[np.ndarray]) -> BaseGeometry:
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

    def _to_main(self, frame: SwathFrame):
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
        """Cells covering ``poly`` (field frame) with swaths at ``angle``."""
        frame = SwathFrame(self.frame.to_field(np.asarray(self.field.exterior.coords[0])), angle)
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
        start = _cell_start(cell, m)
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
        out = PathBuilder()
        res = PartResult(headland_passes=self.passes, reangled=reangled)
        pose = None
        jobs: list[tuple[str, object]] = [("cell", c) for c in cells]
        jobs += [("loops", g) for g in around.values()]
        while jobs:
            i, variant = self._nearest(jobs, pose)
            kind, job = jobs.pop(i)
            if kind == "loops":
                pose = self._drive_loops(out, job, pose, router, res)
                continue
            before = pose
            pose = self._drive_cell(out, job, variant, pose, router, res, jobs)
            if pose != before and not router.can_leave(pose):
                pose = self._back_out(out, pose, router)
        if boundary:
            # the headland last, innermost pass first, each S-shift stepping outwards
            pose = self._drive_loops(out, boundary[::-1], pose, router, res, lateral=-self.w)
        segs = [
            Segment(self.frame.to_field(pc.coords), pc.kind, pc.direction, pc.cutting) for pc in out.pieces
        ]
        res.segments = segs
        res.swaths = sum(1 for s in segs if s.kind == "swath")
        return res

    def _nearest(self, jobs: list, pose) -> tuple[int, Mirror | None]:
        """The job to drive next from ``pose``, and the mirror to start a cell in. The first job is the
        largest cell: one in a corner could leave the mower nowhere to go but back."""
        if pose is None:
            cells = [(job.length, -i) for i, (kind, job) in enumerate(jobs) if kind == "cell"]
            return (-max(cells)[1], MIRRORS[0]) if cells else (0, None)
        best = (math.inf, 0, None)
        for i, (kind, job) in enumerate(jobs):
            if kind == "loops":
                ring = job[0]
                d = 0.0 if pose is None else float(np.hypot(*(ring - np.array(pose[:2])).T).min())
                cand = [(d, None)]
            else:
                cand = [(self._approach(pose, self._cell_start(job, m)), m) for m in MIRRORS]
            for d, m in cand:
                if d < best[0] - 1e-9:
                    best = (d, i, m)
        return best[1], best[2]

    def _approach(self, pose, start) -> float:
        """Rough cost of getting from ``pose`` to ``start``: distance, plus a half circle of radius R
        if the mower must turn round."""
        if pose is None:
            return 0.0
        turn = abs(math.remainder(start[2] - pose[2], 2 * math.pi))
        return math.hypot(start[0] - pose[0], start[1] - pose[1]) + self.r * turn

    def _transit(self, out: PathBuilder, pose, goal, router: Router, res: PartResult) -> None:
        if pose is None:
            return
        if (
            math.hypot(goal[0] - pose[0], goal[1] - pose[1]) < 1e-9
            and abs(math.remainder(goal[2] - pose[2], 2 * math.pi)) < 1e-9
        ):
            return
        m = router.connect(pose, goal) or router.escape(pose, goal) or self._retrace(out, goal, router)
        if m is None:
            res.unresolved_transits += 1
            m = Manoeuvre([(np.array([pose[:2], goal[:2]]), "forward")])
        out.add_manoeuvre(m, "transit", cutting=False)

    def _back_out(self, out: PathBuilder, pose, router: Router) -> tuple:
        """Out of a corner the mower has mowed its way into: back along its path to the first point
        from which a road can be reached (``pose`` if there is none)."""
        for back, start in self._retrace_poses(out):
            if router.can_leave(start):
                out.add_manoeuvre(Manoeuvre(back), "transit", cutting=False)
                return start
        return pose

    def _retrace(self, out: PathBuilder, goal, router: Router) -> Manoeuvre | None:
        """Back along the path driven so far (see :meth:`_retrace_poses`) to a point from which
        ``goal`` can be reached."""
        for back, pose in self._retrace_poses(out):
            m = router.connect(pose, goal)
            if m is not None:
                return Manoeuvre(back + m.pieces)
        return None

    @staticmethod
    def _retrace_poses(out: PathBuilder):
        """(pieces driven back, pose reached) at the ends of the last few pieces of the path, then at
        the start of the last two transits (where the mower came into the corner it is stuck in).

        Every piece of the path is drivable the other way round, so a mower that has mowed its way
        into a corner too tight to turn in can always leave it the way it came."""
        back: list[tuple[np.ndarray, str]] = []
        transits = 0
        for k, pc in enumerate(out.pieces[::-1]):
            back.append((pc.coords[::-1].copy(), "forward" if pc.direction == "reverse" else "reverse"))
            transits += pc.kind == "transit"
            if k < RETRACE_PIECES or pc.kind == "transit":
                yield list(back), _start_pose(pc)
            if transits >= 2:
                return

    def _enter(self, out: PathBuilder, first, pose, router: Router, res: PartResult) -> bool:
        """Transit to the first swath, joining its line anywhere before the swath's start (the swath is
        then extended back to the joining point), so the approach finds room to straighten up."""
        start = _start_pose(first)
        if pose is None:
            return True
        x, y, h = start
        motion = h + (math.pi if first.direction == "reverse" else 0.0)
        back = 0.0
        while back <= 8 * self.r:
            gx, gy = x - back * math.cos(motion), y - back * math.sin(motion)
            if back == 0.0 or self.ok(np.array([[gx, gy], [x, y]])):
                m = router.direct(pose, Pose(gx, gy, h))
                if m is not None:
                    out.add_manoeuvre(m, "transit", cutting=False)
                    out.add(np.array([[gx, gy], [x, y]]), first.kind, first.direction, first.cutting)
                    return True
            else:
                break
            back += 1.0
        m = router.connect(pose, start)
        if m is None and pose != self._stuck_at:
            # perhaps the mower has mowed its way into a corner: get out of it (once per pose)
            m = router.escape(pose, start) or self._retrace(out, start, router)
            self._stuck_at = pose if m is None else None
        if m is None:
            return False
        out.add_manoeuvre(m, "transit", cutting=False)
        return True

    def _drive_cell(self, out, cell: Cell, mirror, pose, router, res, jobs) -> tuple:
        """Cover ``cell`` from the first starting corner that both covers it and can be reached.

        A corner can be coverable but out of reach: a swath that ends at the rounded tip of a slit or
        in a narrow wedge leaves no room to line up on it. Then the other corners are tried. A cell
        that no corner covers whole is covered as far as it goes (round trip) or split in two; so is a
        cell of :data:`SPLIT_UNREACHABLE` swaths or more that no corner reaches (its halves start
        elsewhere).
        """
        n = len(cell.swaths)
        partial: list[tuple[Mirror, CellPath]] = []
        for m in [mirror] + [m for m in MIRRORS if m != mirror]:
            path = self.cover(cell, m)
            if path.done < n:
                partial.append((m, path))
            elif n < SPLIT_UNREACHABLE and not router.can_leave(_end_pose(path.builder.pieces[-1])):
                continue  # a small cell in a corner, ending where the mower could only go back
            elif self._enter(out, path.builder.pieces[0], pose, router, res):
                return self._append(out, path)
        if len(partial) < len(MIRRORS) and n < SPLIT_UNREACHABLE:
            res.unreachable_swaths += n  # coverable, but from nowhere the mower can get to
            return pose
        if self.pattern == "round_trip":
            for m, path in sorted(partial, key=lambda mp: -mp[1].done)[:2]:
                if path.done and self._enter(out, path.builder.pieces[0], pose, router, res):
                    rest = cell.swaths[path.done :] if m.fx > 0 else cell.swaths[: n - path.done]
                    jobs.append(("cell", Cell(rest, cell.frame)))
                    return self._append(out, path)
        if n > 1:
            jobs.append(("cell", Cell(cell.swaths[: n // 2], cell.frame)))
            jobs.append(("cell", Cell(cell.swaths[n // 2 :], cell.frame)))
            return pose
        res.unreachable_swaths += n
        return pose

    @staticmethod
    def _append(out: PathBuilder, path: CellPath) -> tuple:
        for pc in path.builder.pieces:
            out.add(pc.coords, pc.kind, pc.direction, pc.cutting)
        return _end_pose(path.builder.pieces[-1])

    def _find_join(self, ring: np.ndarray, pose, router: Router):
        """Where on ``ring`` the mower can join it from ``pose``: (manoeuvre, arc length) or None.

        Joins are on straight stretches, so the transit ends exactly on the loop's heading."""
        line = shapely.LineString(ring)
        near = float(line.project(shapely.Point(pose[0], pose[1])))
        for at in straight_stations(ring, near, 12.0 * self.r + 20.0)[:60]:
            m = router.direct(pose, ring_pose(ring, at)[0])
            if m is not None:
                return m, at
        return None

    def _join_loops(self, out: PathBuilder, group: list[np.ndarray], pose, router: Router, lateral: float):
        """A way onto the first loop of ``group``: from ``pose``, else after backing out along the path
        driven so far; the loops are reversed (and the lateral shift with them) if joined the other
        way round. Returns (join or None, group, lateral)."""
        flipped = [g[::-1].copy() for g in group]
        starts = itertools.chain([([], pose)], self._retrace_poses(out))
        for back, start in starts:
            for loops, lat in ((group, lateral), (flipped, -lateral)):
                join = self._find_join(loops[0], start, router)
                if join is not None:
                    m, at = join
                    return (Manoeuvre(back + m.pieces), at), loops, lat
        return None, group, lateral

    def _drive_loops(self, out, group: list[np.ndarray], pose, router, res, lateral: float | None = None):
        """Drive nested loops one after the other, each joined to the next by an S-shift of ``lateral``
        (default W to the left: away from the hole the loops surround). If the loops cannot be joined
        in their own sense they are driven the other way round."""
        lateral = self.w if lateral is None else lateral
        if pose is None:
            ring = ring_from(group[0], longest_edge_start(group[0]))  # middle of the longest straight
        else:
            join, group, lateral = self._join_loops(out, group, pose, router, lateral)
            if join is not None:
                m, at = join
                out.add_manoeuvre(m, "transit", cutting=False)
                ring = ring_from(group[0], at)
            else:
                ring = ring_from(group[0], _straight_near(group[0], pose))
                self._transit(out, pose, ring_pose(ring, 0.0)[0], router, res)
        for k, _ in enumerate(group):
            out.add(ring, "headland", "forward")
            d = ring[-1] - ring[-2]
            end = Pose(float(ring[-1, 0]), float(ring[-1, 1]), math.atan2(d[1], d[0]))  # as the loop arrives
            if k + 1 == len(group):
                return end
            nxt = group[k + 1]
            shift = shift_to_loop(end, nxt, lateral, self.r, self.ok)
            if shift is not None:
                m, d = shift
                out.add_manoeuvre(m, "turn")
                ring = ring_from(nxt, d)
            else:
                ring = ring_from(nxt, _straight_near(nxt, end))
                self._transit(out, end, ring_pose(ring, 0.0)[0], router, res)
        return ring_pose(ring, 0.0)[0]


def _straight_near(ring: np.ndarray, pose) -> float:
    """Arc length of the first point on a straight stretch of ``ring`` at or after the point nearest
    ``pose``. A loop is started (and left) there: its curves are sampled polygon arcs built with a
    margin on R, and a manoeuvre of radius exactly R attached to one would turn tighter than R where
    the two meet."""
    line = shapely.LineString(ring)
    near = float(line.project(shapely.Point(pose[0], pose[1])))
    stations = straight_stations(ring, near, line.length)
    return stations[0] if stations else near


def _signed_area(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1]))


def _cell_start(cell: Cell, m: Mirror) -> Pose:
    """Pose where the pattern would start the cell in mirror ``m`` (the first line is driven forward,
    facing +y' unless mirrored in y')."""
    s = cell.swaths[0] if m.fx > 0 else cell.swaths[-1]
    return Pose(s.x, s.a if m.fy > 0 else s.b, math.pi / 2 if m.fy > 0 else -math.pi / 2)


def _motion(coords: np.ndarray, at_end: bool) -> float:
    d = coords[-1] - coords[-2] if at_end else coords[1] - coords[0]
    return math.atan2(d[1], d[0])


def _start_pose(pc) -> Pose:
    h = _motion(pc.coords, False) + (math.pi if pc.direction == "reverse" else 0.0)
    return Pose(float(pc.coords[0, 0]), float(pc.coords[0, 1]), h)


def _end_pose(pc) -> Pose:
    h = _motion(pc.coords, True) + (math.pi if pc.direction == "reverse" else 0.0)
    return Pose(float(pc.coords[-1, 0]), float(pc.coords[-1, 1]), h)


def _duration(segments: list[Segment], p: PlanParams) -> float:
    t = 0.0
    for s in segments:
        if s.kind == "turn":
            v = min(p.turn_speed_mps, p.reverse_speed_mps) if s.direction == "reverse" else p.turn_speed_mps
        else:
            v = p.reverse_speed_mps if s.direction == "reverse" else p.speed_mps
        t += s.length / v
    return t + _cusps(segments) * p.cusp_time_s


def _cusps(segments: list[Segment]) -> int:
    return sum(1 for a, b in itertools.pairwise(segments) if a.direction != b.direction)


def _turns(segments: list[Segment]) -> int:
    starts = [s.kind == "turn" and (i == 0 or segments[i - 1].kind != "turn") for i, s in enumerate(segments)]
    return sum(starts)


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
            # the hop to the next part leaves the field: the plan marks it (exempt), the mower is told it
            # may, and it is a forward path of the turning radius, not a straight line kinked at both ends
            exempt.append(len(segments))
            start, goal = _end_pose(segments[-1]), _start_pose(part.segments[0])
            paths = dubins(start, goal, params.turn_radius)
            hop = paths[0].points() if paths else np.array([start[:2], goal[:2]])
            segments.append(Segment(hop, "transit", cutting=False))
        segments.extend(part.segments)
        swaths += part.swaths
        unresolved += part.unresolved_transits
        unreachable += part.unreachable_swaths
        used_passes = min(used_passes, part.headland_passes)
    return FieldPlan(segments, exempt, swaths, unresolved, used_passes, unreachable, reangled)


def plan_field(polygon: BaseGeometry, params: PlanParams) -> Plan:
    """Plan a coverage path for ``polygon`` (local metres; holes are exclusion zones) whose whole
    vehicle, body and wheels, not only its deck, stays in the field (:mod:`.footprint`)."""
    return footprint.fitted(check_field(polygon), params, plan_deck)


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
    if params.angle_deg is None:
        ranked = rank_angles(field_geom, params, patterns, min(passes_for.values()))
        region = max(polygons_of(field_geom), key=lambda g: g.area)
        options = sorted((ranked[p][0][0], p, shortlist(ranked[p], region)) for p in patterns)
    else:
        est = {p: estimate(field_geom, params, p, passes_for[p], params.angle_deg) for p in patterns}
        options = sorted((est[p], p, [params.angle_deg]) for p in patterns)
    best = None
    for _, pattern, angles in options:
        # a short list of angles, each planned in full; the coverage sweep runs only for the winner
        planned = parallel.plan_angles(field_geom, params, pattern, angles, passes_for[pattern], plan_once)
        planned = [(a, r) for a, r in planned if r.segments]
        if not planned:
            continue
        angle, result = min(
            planned, key=lambda ar: _duration(ar[1].segments, params) + 1e6 * ar[1].unresolved_transits
        )
        cand = _candidate(pattern, angle, result, field_geom, w)
        if best is None or _objective(cand, params, field_geom) < _objective(best, params, field_geom):
            best = cand
        # the cheap estimate picked this pattern first; plan the other only if this one disappoints
        if not cand.plan.unresolved_transits and cand.missed_fraction < GOOD_ENOUGH_MISSED:
            break
    if best is not None and best.plan.reangled:
        # the winner again with a swath angle per large cell (L and U arms), kept if it does better
        pattern, angle = best.pattern, best.angle
        result = plan_once(field_geom, params, pattern, angle, passes_for[pattern], reangle=True)
        if result.segments:
            cand = _candidate(pattern, angle, result, field_geom, w)
            if _objective(cand, params, field_geom) < _objective(best, params, field_geom):
                best = cand
    if best is None:
        raise PlanningError(
            f"field ({field_geom.area:.1f} m2) is too small to mow with a {w:g} m cutter and a "
            f"{params.min_turn_radius_m:g} m turning radius"
        )
    pattern, angle, chosen = best.pattern, best.angle, best.plan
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
    t_clean = time.perf_counter() - t_clean
    stats = {
        "pattern": pattern,
        "angle_deg": round(float(angle) % 180.0, 6),
        "headland_passes": chosen.headland_passes,
        "field_area_m2": float(field_geom.area),
        "path_length_m": sum(s.length for s in segments),
        "cutting_length_m": sum(s.length for s in segments if s.cutting),
        "swaths": chosen.swaths,
        "turns": _turns(segments),
        "reversals": _cusps(segments),
        "transits": sum(1 for s in segments if s.kind == "transit"),
        "unresolved_transits": unresolved,
        "unreachable_swaths": unreachable,
        "est_duration_s": drive_seconds(segments, params.speed_mps, params.reverse_speed_mps),
        "predicted_missed_fraction": missed,
        "missed_area_m2": missed * field_geom.area,
        "cut_width_m": w,
        "min_turn_radius_m": params.min_turn_radius_m,
        "planned_turn_radius_m": params.turn_radius,
        "sweep_seconds": best.sweep_seconds,
        "cleanup_passes": cleaned.passes,
        # detours from the last headland pass into corners (their segments are driven like cleanup passes)
        "corner_detour_passes": sum(1 for i in detours if segments[i].cutting),
        "corner_detour_seqs": detours,
        "cleanup_from_seq": cleanup_from,
        "cleanup_seconds": t_clean,
        "unmowed_regions": cleaned.unmowed_regions,
    }
    stats["planning_seconds"] = time.perf_counter() - t0
    return Plan(segments, stats, exempt=chosen.exempt, uncut=cleaned.left)


def _candidate(pattern: str, angle: float, plan: FieldPlan, field_geom: BaseGeometry, w: float) -> Candidate:
    """A planned option with its coverage sweep, as :func:`plan_deck` compares them."""
    t_sweep = time.perf_counter()
    left = metrics.uncut(plan.segments, field_geom, w)
    missed = left.area / field_geom.area if field_geom.area > 0 else 0.0
    return Candidate(pattern, angle, plan, missed, time.perf_counter() - t_sweep, left)


def _objective(cand: Candidate, params: PlanParams, field_geom: BaseGeometry) -> float:
    """Time to mow, plus three times what mowing the grass left uncut would take, plus a heavy price
    for every transit that could not be planned inside the field."""
    missed_time = cand.missed_fraction * field_geom.area / params.cut_width_m / params.speed_mps
    return _duration(cand.plan.segments, params) + 3.0 * missed_time + 1e6 * cand.plan.unresolved_transits


__all__ = ["plan_field", "plan_once", "replace"]
