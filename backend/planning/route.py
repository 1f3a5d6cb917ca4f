"""The route stage: driving the headland loops, ordering the cells and planning transits between them.

:class:`PartRoute` drives one part of the field: nearest cell or obstacle loops next, each cell from the
first corner that covers it and can be reached, backing out of corners the mower has mowed itself into,
the boundary's headland loops last. :func:`part_hop` joins one part to the next.

Transits stay inside the region the cutter centre may use (so they never leave the field nor cross an
exclusion zone) and keep curvature radius >= R: a forward or reverse Dubins path, else one through a
waypoint on a headland loop (:class:`Router`), which is itself a drivable road around the field and every
obstacle.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.ops import substring

from backend.planning.decompose import Cell
from backend.planning.geometry import straight
from backend.planning.patterns import CellPath, Mirror, PathBuilder, Piece
from backend.planning.turns import Manoeuvre, Pose, dubins, dubins_candidates, s_curve_length
from backend.planning.types import Segment
from protocol.plan_format import Direction

Checker = Callable[[np.ndarray], bool]
#: pieces of constant driving direction, driven one after the other
Way = list[tuple[NDArray[np.float64], Direction]]
#: where a transit may start: (pieces driven back along the path to get there, pose reached)
Start = tuple[Way, Pose]
#: lengths of the straight a transit may start with to get out of a corner (m)
BACK_OUT_M = (2.0, 4.0, 8.0, 16.0)
#: the longest transit driven in reverse as one Dubins path (m): backing out of a corner and lining up
#: on the next edge, not a drive across the field backwards (docs/ARCHITECTURE.md, the plan stage)
MAX_REVERSE_M = 16.0
#: road stations tried for getting onto and off a road (:meth:`Router.via_road`)
ROAD_TRIES = 8


def ring_pose(coords: np.ndarray, dist: float) -> tuple[Pose, int]:
    """Pose at arc length ``dist`` along a closed ring and the index of the segment it lies on."""
    seg = np.diff(coords, axis=0)
    lens = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(lens)])
    dist = dist % cum[-1]
    i = int(np.clip(np.searchsorted(cum, dist, side="right") - 1, 0, len(seg) - 1))
    f = (dist - cum[i]) / lens[i] if lens[i] > 0 else 0.0
    p = coords[i] + f * seg[i]
    heading = math.atan2(seg[i, 1], seg[i, 0])
    if f < 1e-9:
        # at a vertex the tangent lies halfway between the two chords, as on a sampled arc
        prev = seg[i - 1] if i > 0 else seg[-1]
        heading += math.remainder(math.atan2(prev[1], prev[0]) - heading, 2 * math.pi) / 2
    return Pose(float(p[0]), float(p[1]), heading), i


def ring_from(coords: np.ndarray, dist: float) -> np.ndarray:
    """The closed ring re-started at arc length ``dist`` (start and end point equal)."""
    (x, y, _), i = ring_pose(coords, dist)
    body = np.vstack([coords[i + 1 : -1], coords[: i + 1]])
    pts = np.vstack([[x, y], body, [x, y]])
    keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9])
    ring: NDArray[np.float64] = pts[keep]
    return ring


def straight_stations(ring: np.ndarray, start: float, reach: float, step: float = 1.0) -> list[float]:
    """Arc lengths, from ``start`` onwards (around the ring, within ``reach``), of points on straight
    stretches: chords of 1 m or more, keeping 0.25 m from their ends. Falls back to the ring's vertices
    when it has no straight stretch (a loop around a small tree)."""
    seg = np.diff(ring, axis=0)
    lens = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(lens)])
    total = cum[-1]
    out = []
    for i in np.nonzero(lens >= 1.0)[0]:
        out.extend(np.arange(cum[i] + 0.25, cum[i + 1] - 0.25 + 1e-9, step).tolist())
    if not out:
        out = cum[:-1].tolist()  # no straight stretch: the loop's own vertices
    ahead = sorted(((d - start) % total, d) for d in out)
    return [d for a, d in ahead if a <= reach]


def longest_edge_start(coords: np.ndarray) -> float:
    """Arc length of the middle of the ring's longest straight run (collinear edges merged), where a
    loop can start and end on a straight line, ready for an S-shift."""
    lens = np.hypot(*np.diff(coords, axis=0).T)
    # merge collinear runs so a long straight side made of several edges counts as one
    heading = np.arctan2(*np.diff(coords, axis=0).T[::-1])
    best, best_len, run_start, run_len = 0, -1.0, 0, 0.0
    cum = np.concatenate([[0.0], np.cumsum(lens)])
    for i in range(len(lens)):
        if i > 0 and abs(math.remainder(heading[i] - heading[i - 1], 2 * math.pi)) < 1e-6:
            run_len += lens[i]
        else:
            run_start, run_len = i, lens[i]
        if run_len > best_len:
            best, best_len = run_start, run_len
    return float(cum[best] + best_len / 2)


class Router:
    """Plans transits between poses inside the centre region."""

    def __init__(
        self,
        ok: Checker,
        radius: float,
        roads: list[np.ndarray],
        spacing: float = 6.0,
        inside: Checker | None = None,
        max_reverse: float = MAX_REVERSE_M,
    ) -> None:
        """``ok``: whether a sampled path stays inside; ``inside``, if given: whether some points all lie
        inside (a quick test that rules out paths before they are sampled); ``max_reverse``: the longest
        reverse path :meth:`direct` offers."""
        self.ok = ok
        self.inside = inside
        self.max_reverse = max_reverse
        # the last goal :meth:`connect` was asked for, with the legs from road waypoints to it
        self._legs_to: tuple[Pose | None, dict[int, Manoeuvre | None]] = (None, {})
        self.radius = radius
        self.roads = roads
        poses = []
        for ring in roads:
            length = float(np.hypot(*np.diff(ring, axis=0).T).sum())
            for d in np.arange(0.0, length, spacing):
                (x, y, h), _ = ring_pose(ring, float(d))
                poses.append(Pose(x, y, h))
                poses.append(Pose(x, y, h + math.pi))
        self.waypoints = np.array(poses) if poses else np.empty((0, 3))

    def direct(self, p: Pose, q: Pose) -> Manoeuvre | None:
        """Shortest forward or (up to :attr:`max_reverse` m) reverse Dubins path from p to q that stays
        inside."""
        for m in dubins_candidates(p, q, self.radius, inside=self.inside, max_reverse=self.max_reverse):
            if self.ok(m.points()):
                return m
        return None

    def can_leave(self, p: Pose, tries: int = 8) -> bool:
        """Whether one of the nearest road waypoints can be reached from ``p`` directly."""
        w = self.waypoints
        if not len(w):
            return True
        near = np.argsort(np.hypot(w[:, 0] - p[0], w[:, 1] - p[1]), kind="stable")[:tries]
        return any(self.direct(p, Pose(*map(float, w[i]))) is not None for i in near)

    def escape(self, p: Pose, q: Pose, tries: int = 40) -> Manoeuvre | None:
        """:meth:`connect` after a straight back (or on) along the heading: what gets the mower out of
        a corner it has just mowed its way into, where the line it came along is clear and a few
        metres along it there is room for a curve of radius R."""
        x, y, h = p
        ways: tuple[tuple[Direction, float], ...] = (("reverse", -1.0), ("forward", 1.0))
        for d in BACK_OUT_M:
            for direction, sign in ways:
                line = straight(x, y, h, sign * d)
                if not self.ok(line):
                    continue
                rest = self.connect(Pose(float(line[-1, 0]), float(line[-1, 1]), h), q, tries)
                if rest is not None:
                    return Manoeuvre([(line, direction), *rest.pieces])
        return None

    def connect(self, p: Pose, q: Pose, tries: int = 40) -> Manoeuvre | None:
        """Direct, else through one waypoint on a road."""
        m = self.direct(p, q)
        if m is not None or not len(self.waypoints):
            return m
        w = self.waypoints
        if self._legs_to[0] != q:
            self._legs_to = (q, {})
        legs = self._legs_to[1]
        cost = np.hypot(w[:, 0] - p[0], w[:, 1] - p[1]) + np.hypot(w[:, 0] - q[0], w[:, 1] - q[1])
        best = None
        for i in np.argsort(cost, kind="stable")[:tries]:
            if best is not None and cost[i] >= best.length:
                break  # the straight distance through this waypoint and all later ones is no shorter
            wp = Pose(*map(float, w[i]))
            # the leg onto the goal first: it is the one that fails where the goal lies in a corner,
            # and the one an escape or a retrace asks for again from its next start
            if i not in legs:
                legs[i] = self.direct(wp, q)
            b = legs[i]
            if b is None:
                continue
            a = self.direct(p, wp)
            if a is None:
                continue
            cand = Manoeuvre(a.pieces + b.pieces)
            if best is None or cand.length < best.length:
                best = cand
        return best

    def via_road(
        self, pose: Pose, goal: Pose, direct: Callable[[Pose, Pose], Manoeuvre | None] | None = None
    ) -> Way | None:
        """Along a road (a headland loop, driven either way round) from near ``pose`` to near ``goal``:
        onto it and off it by ``direct`` paths (default :meth:`direct`), joined at straight stretches
        of the loop, the road itself driven forward. Pieces of the way, or None."""
        direct = direct or self.direct
        for ring in self.roads:
            for loop in (ring, ring[::-1].copy()):
                line = shapely.LineString(loop)
                total = line.length
                stations = np.array(straight_stations(loop, 0.0, total, step=2.0))
                if not len(stations):
                    continue
                pts = shapely.get_coordinates(shapely.line_interpolate_point(line, stations))
                near_p = np.argsort(np.hypot(*(pts - np.array(pose[:2])).T), kind="stable")[:ROAD_TRIES]
                near_q = np.argsort(np.hypot(*(pts - np.array(goal[:2])).T), kind="stable")[:ROAD_TRIES]
                on = next(
                    ((i, m) for i in near_p if (m := direct(pose, ring_pose(loop, stations[i])[0]))),
                    None,
                )
                if on is None:
                    continue
                off = next(
                    ((j, m) for j in near_q if (m := direct(ring_pose(loop, stations[j])[0], goal))),
                    None,
                )
                if off is None:
                    continue
                a, b = float(stations[on[0]]), float(stations[off[0]])
                along = substring(shapely.LineString(ring_from(loop, a)), 0.0, (b - a) % total)
                road = np.asarray(along.coords)
                pieces = list(on[1].pieces)
                if len(road) >= 2 and along.length > 1e-6:
                    pieces.append((road, "forward"))
                return pieces + list(off[1].pieces)
        return None


def shift_to_loop(
    p: Pose, ring: np.ndarray, lateral: float, radius: float, ok: Checker
) -> tuple[Manoeuvre, float] | None:
    """S-shift from pose ``p`` onto a neighbouring loop ``lateral`` metres to the left.

    The shift ends on a straight stretch of ``ring`` (so it meets the loop on its exact heading), as
    soon after one S-shift length as the field allows. Returns (manoeuvre, arc length on ``ring`` where
    the shift ends) or None.
    """
    line = shapely.LineString(ring)
    ls = s_curve_length(lateral, radius)
    x, y, h = p
    d0 = float(line.project(shapely.Point(x, y)))
    for d in straight_stations(ring, d0 + ls, 8.0 * radius, step=0.5):
        q, _ = ring_pose(ring, d)
        if abs(math.remainder(q[2] - h, 2 * math.pi)) > math.radians(60):
            continue
        ahead = (q[0] - x) * math.cos(h) + (q[1] - y) * math.sin(h)
        for m in dubins_candidates(p, q, radius, reverse=False):
            if m.length >= 2.0 * abs(ahead) + 2 * radius:
                break
            if ok(m.points()):
                return m, d
    return None


#: the four corners a cell's pattern can start in
MIRRORS = (Mirror(1, 1), Mirror(1, -1), Mirror(-1, 1), Mirror(-1, -1))
SPLIT_UNREACHABLE = 4  # swaths
RETRACE_PIECES = 3  # pieces back along its own path where a transit looks for room to turn
#: a job of the route stage: ("cell", a cell) or ("loops", the nested loops around one obstacle)
Job = tuple[str, Cell | list[NDArray[np.float64]]]


class PartRoute:
    """The route stage of one part, in its swath frame: the order in which its cells and the loops
    around its obstacles are driven, the transits between them, and the headland loops last.

    ``cover(cell, mirror)`` is the cell's pattern from one of its corners and ``cell_start(cell, mirror)``
    the pose it starts at; ``ok`` tells whether sampled points stay inside the part.
    """

    def __init__(
        self,
        router: Router,
        ok: Checker,
        width: float,
        pattern: str,
        cover: Callable[[Cell, Mirror], CellPath],
        cell_start: Callable[[Cell, Mirror], Pose],
    ) -> None:
        self.router = router
        self.ok = ok
        self.w, self.r = width, router.radius
        self.pattern = pattern
        self.cover = cover
        self._cell_start = cell_start
        self.unresolved_transits = 0
        self.unreachable_swaths = 0
        self._stuck_at: Pose | None = None  # a pose from which even escaping failed

    def drive(
        self, cells: list[Cell], obstacle_loops: list[list[np.ndarray]], boundary: list[np.ndarray]
    ) -> list[Piece]:
        """The part's path: nearest job next (a cell or the loops around one obstacle), starting with
        the largest cell; the ``boundary`` loops last, innermost pass first, each S-shift stepping
        outwards."""
        out = PathBuilder()
        pose: Pose | None = None
        jobs: list[Job] = [("cell", c) for c in cells]
        jobs += [("loops", g) for g in obstacle_loops]
        while jobs:
            i, variant = self._nearest(jobs, pose)
            kind, job = jobs.pop(i)
            if kind == "loops":
                assert isinstance(job, list)
                pose = self._drive_loops(out, job, pose)
                continue
            assert isinstance(job, Cell) and variant is not None  # a cell always has a starting corner
            before = pose
            pose = self._drive_cell(out, job, variant, pose, jobs)
            if pose is not None and pose != before and not self.router.can_leave(pose):
                pose = self._back_out(out, pose)
        if boundary:
            pose = self._drive_loops(out, boundary[::-1], pose, lateral=-self.w)
        return out.pieces

    def _nearest(self, jobs: list[Job], pose: Pose | None) -> tuple[int, Mirror | None]:
        """The job to drive next from ``pose``, and the mirror to start a cell in. The first job is the
        largest cell: one in a corner could leave the mower nowhere to go but back."""
        if pose is None:
            cells = [(job.length, -i) for i, (_, job) in enumerate(jobs) if isinstance(job, Cell)]
            return (-max(cells)[1], MIRRORS[0]) if cells else (0, None)
        best: tuple[float, int, Mirror | None] = (math.inf, 0, None)
        for i, (kind, job) in enumerate(jobs):
            cand: list[tuple[float, Mirror | None]]
            if kind == "loops":
                assert isinstance(job, list)
                ring = job[0]
                d = 0.0 if pose is None else float(np.hypot(*(ring - np.array(pose[:2])).T).min())
                cand = [(d, None)]
            else:
                assert isinstance(job, Cell)
                cand = [(self._approach(pose, self._cell_start(job, m)), m) for m in MIRRORS]
            for d, m in cand:
                if d < best[0] - 1e-9:
                    best = (d, i, m)
        return best[1], best[2]

    def _approach(self, pose: Pose | None, start: Pose) -> float:
        """Rough cost of getting from ``pose`` to ``start``: distance, plus a half circle of radius R
        if the mower must turn round."""
        if pose is None:
            return 0.0
        turn = abs(math.remainder(start[2] - pose[2], 2 * math.pi))
        return math.hypot(start[0] - pose[0], start[1] - pose[1]) + self.r * turn

    def _transit(self, out: PathBuilder, pose: Pose | None, goal: Pose) -> None:
        if pose is None:
            return
        if (
            math.hypot(goal[0] - pose[0], goal[1] - pose[1]) < 1e-9
            and abs(math.remainder(goal[2] - pose[2], 2 * math.pi)) < 1e-9
        ):
            return
        m = self.router.connect(pose, goal) or self.router.escape(pose, goal) or self._retrace(out, goal)
        if m is None:
            self.unresolved_transits += 1
            m = Manoeuvre([(np.array([pose[:2], goal[:2]]), "forward")])
        out.add_manoeuvre(m, "transit", cutting=False)

    def _back_out(self, out: PathBuilder, pose: Pose) -> Pose:
        """Out of a corner the mower has mowed its way into: back along its path to the first point
        from which a road can be reached (``pose`` if there is none)."""
        for back, start in self._retrace_poses(out):
            if self.router.can_leave(start):
                out.add_manoeuvre(Manoeuvre(back), "transit", cutting=False)
                return start
        return pose

    def _retrace(self, out: PathBuilder, goal: Pose) -> Manoeuvre | None:
        """Back along the path driven so far (see :meth:`_retrace_poses`) to a point from which
        ``goal`` can be reached."""
        for back, pose in self._retrace_poses(out):
            m = self.router.connect(pose, goal)
            if m is not None:
                return Manoeuvre(back + m.pieces)
        return None

    @staticmethod
    def _retrace_poses(out: PathBuilder) -> Iterator[Start]:
        """(pieces driven back, pose reached) at the ends of the last few pieces of the path, then at
        the start of the last two transits (where the mower came into the corner it is stuck in).

        Every piece of the path is drivable the other way round, so a mower that has mowed its way
        into a corner too tight to turn in can always leave it the way it came."""
        back: Way = []
        transits = 0
        for k, pc in enumerate(out.pieces[::-1]):
            back.append((pc.coords[::-1].copy(), "forward" if pc.direction == "reverse" else "reverse"))
            transits += pc.kind == "transit"
            if k < RETRACE_PIECES or pc.kind == "transit":
                yield list(back), _start_pose(pc)
            if transits >= 2:
                return

    def _enter(self, out: PathBuilder, first: Piece, pose: Pose | None, retrace: bool = True) -> bool:
        """Transit to the first swath, joining its line anywhere before the swath's start (the swath is
        then extended back to the joining point), so the approach finds room to straighten up; with
        ``retrace``, if need be after driving back along the path out of a corner."""
        start = _start_pose(first)
        if pose is None:
            return True
        if self._ways_in(out, first, pose, start):
            return True
        return retrace and self._enter_by_retrace(out, start, pose)

    def _enter_by_retrace(self, out: PathBuilder, start: Pose, pose: Pose | None) -> bool:
        """Back along the path out of the corner the mower is in, then to ``start`` (once per pose)."""
        if pose is None or pose == self._stuck_at:
            return False
        m = self._retrace(out, start)
        self._stuck_at = pose if m is None else None
        if m is None:
            return False
        out.add_manoeuvre(m, "transit", cutting=False)
        return True

    def _ways_in(self, out: PathBuilder, first: Piece, pose: Pose, start: Pose) -> bool:
        """:meth:`_enter` without driving back along the path."""
        x, y, h = start
        motion = h + (math.pi if first.direction == "reverse" else 0.0)
        back = 0.0
        while back <= 8 * self.r:
            gx, gy = x - back * math.cos(motion), y - back * math.sin(motion)
            if back == 0.0 or self.ok(np.array([[gx, gy], [x, y]])):
                m = self.router.direct(pose, Pose(gx, gy, h))
                if m is not None:
                    out.add_manoeuvre(m, "transit", cutting=False)
                    out.add(np.array([[gx, gy], [x, y]]), first.kind, first.direction, first.cutting)
                    return True
            else:
                break
            back += 1.0
        m = self.router.connect(pose, start)
        if m is None and pose != self._stuck_at:
            # perhaps the mower has mowed its way into a corner: get out of it, else along a road
            m = self.router.escape(pose, start)
            if m is None:
                road = self.router.via_road(pose, start)
                m = Manoeuvre(road) if road is not None else None
        if m is None:
            return False
        out.add_manoeuvre(m, "transit", cutting=False)
        return True

    def _drive_cell(
        self, out: PathBuilder, cell: Cell, mirror: Mirror, pose: Pose | None, jobs: list[Job]
    ) -> Pose | None:
        """Cover ``cell`` from the first starting corner that both covers it and can be reached.

        A corner can be coverable but out of reach: a swath that ends at the rounded tip of a slit or
        in a narrow wedge leaves no room to line up on it. Then the other corners are tried. A cell
        that no corner covers whole is covered as far as it goes (round trip) or split in two; so is a
        cell of :data:`SPLIT_UNREACHABLE` swaths or more that no corner reaches (its halves start
        elsewhere).
        """
        n = len(cell.swaths)
        partial: list[tuple[Mirror, CellPath]] = []
        whole: list[CellPath] = []
        for m in [mirror] + [m for m in MIRRORS if m != mirror]:
            path = self.cover(cell, m)
            if path.done < n:
                partial.append((m, path))
            elif n < SPLIT_UNREACHABLE and not self.router.can_leave(_end_pose(path.builder.pieces[-1])):
                continue  # a small cell in a corner, ending where the mower could only go back
            elif self._enter(out, path.builder.pieces[0], pose, retrace=False):
                return self._append(out, path)
            else:
                whole.append(path)
        # no corner is reached from here: drive back along the path to where one is (the whole cell
        # just mowed, perhaps, so only once no other corner can be reached without it)
        for path in whole:
            if self._enter_by_retrace(out, _start_pose(path.builder.pieces[0]), pose):
                return self._append(out, path)
        if len(partial) < len(MIRRORS) and n < SPLIT_UNREACHABLE:
            self.unreachable_swaths += n  # coverable, but from nowhere the mower can get to
            return pose
        if self.pattern == "round_trip":
            for m, path in sorted(partial, key=lambda mp: -mp[1].done)[:2]:
                if path.done and self._enter(out, path.builder.pieces[0], pose):
                    rest = cell.swaths[path.done :] if m.fx > 0 else cell.swaths[: n - path.done]
                    jobs.append(("cell", Cell(rest, cell.frame)))
                    return self._append(out, path)
        if n > 1:
            jobs.append(("cell", Cell(cell.swaths[: n // 2], cell.frame)))
            jobs.append(("cell", Cell(cell.swaths[n // 2 :], cell.frame)))
            return pose
        self.unreachable_swaths += n
        return pose

    @staticmethod
    def _append(out: PathBuilder, path: CellPath) -> Pose:
        for pc in path.builder.pieces:
            out.add(pc.coords, pc.kind, pc.direction, pc.cutting)
        return _end_pose(path.builder.pieces[-1])

    def _find_join(self, ring: np.ndarray, pose: Pose) -> tuple[Manoeuvre, float] | None:
        """Where on ``ring`` the mower can join it from ``pose``: (manoeuvre, arc length) or None.

        Joins are on straight stretches, so the transit ends exactly on the loop's heading."""
        line = shapely.LineString(ring)
        near = float(line.project(shapely.Point(pose[0], pose[1])))
        for at in straight_stations(ring, near, 12.0 * self.r + 20.0)[:60]:
            m = self.router.direct(pose, ring_pose(ring, at)[0])
            if m is not None:
                return m, at
        return None

    def _join_loops(
        self, out: PathBuilder, group: list[np.ndarray], pose: Pose, lateral: float
    ) -> tuple[tuple[Manoeuvre, float] | None, list[np.ndarray], float]:
        """A way onto the first loop of ``group``: from ``pose``, else after backing out along the path
        driven so far; the loops are reversed (and the lateral shift with them) if joined the other
        way round. Returns (join or None, group, lateral)."""
        flipped = [g[::-1].copy() for g in group]
        here: list[Start] = [([], pose)]
        starts = itertools.chain(here, self._retrace_poses(out))
        for back, start in starts:
            for loops, lat in ((group, lateral), (flipped, -lateral)):
                join = self._find_join(loops[0], start)
                if join is not None:
                    m, at = join
                    return (Manoeuvre(back + m.pieces), at), loops, lat
        return None, group, lateral

    def _drive_loops(
        self, out: PathBuilder, group: list[np.ndarray], pose: Pose | None, lateral: float | None = None
    ) -> Pose:
        """Drive nested loops one after the other, each joined to the next by an S-shift of ``lateral``
        (default W to the left: away from the hole the loops surround). If the loops cannot be joined
        in their own sense they are driven the other way round."""
        lateral = self.w if lateral is None else lateral
        if pose is None:
            ring = ring_from(group[0], longest_edge_start(group[0]))  # middle of the longest straight
        else:
            join, group, lateral = self._join_loops(out, group, pose, lateral)
            if join is not None:
                m, at = join
                out.add_manoeuvre(m, "transit", cutting=False)
                ring = ring_from(group[0], at)
            else:
                ring = ring_from(group[0], _straight_near(group[0], pose))
                self._transit(out, pose, ring_pose(ring, 0.0)[0])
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
                self._transit(out, end, ring_pose(ring, 0.0)[0])
        return ring_pose(ring, 0.0)[0]


def _straight_near(ring: np.ndarray, pose: Pose) -> float:
    """Arc length of the first point on a straight stretch of ``ring`` at or after the point nearest
    ``pose``. A loop is started (and left) there: its curves are sampled polygon arcs built with a
    margin on R, and a manoeuvre of radius exactly R attached to one would turn tighter than R where
    the two meet."""
    line = shapely.LineString(ring)
    near = float(line.project(shapely.Point(pose[0], pose[1])))
    stations = straight_stations(ring, near, line.length)
    return stations[0] if stations else near


def cell_start_pose(cell: Cell, m: Mirror) -> Pose:
    """Pose where the pattern would start the cell in mirror ``m`` (the first line is driven forward,
    facing +y' unless mirrored in y')."""
    s = cell.swaths[0] if m.fx > 0 else cell.swaths[-1]
    return Pose(s.x, s.a if m.fy > 0 else s.b, math.pi / 2 if m.fy > 0 else -math.pi / 2)


def _motion(coords: np.ndarray, at_end: bool) -> float:
    d = coords[-1] - coords[-2] if at_end else coords[1] - coords[0]
    return math.atan2(d[1], d[0])


def _start_pose(pc: Piece | Segment) -> Pose:
    h = _motion(pc.coords, False) + (math.pi if pc.direction == "reverse" else 0.0)
    return Pose(float(pc.coords[0, 0]), float(pc.coords[0, 1]), h)


def _end_pose(pc: Piece | Segment) -> Pose:
    h = _motion(pc.coords, True) + (math.pi if pc.direction == "reverse" else 0.0)
    return Pose(float(pc.coords[-1, 0]), float(pc.coords[-1, 1]), h)


def part_hop(segments: list[Segment], nxt: list[Segment], radius: float) -> Segment:
    """The hop from the end of ``segments`` to the start of the next part's ``nxt``. It leaves the field
    (the plan marks it, and the mower is told it may), and is a forward path of the turning radius, not a
    straight line kinked at both ends."""
    start, goal = _end_pose(segments[-1]), _start_pose(nxt[0])
    paths = dubins(start, goal, radius)
    hop = paths[0].points() if paths else np.array([start[:2], goal[:2]])
    return Segment(hop, "transit", cutting=False)
