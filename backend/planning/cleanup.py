"""The last stage: mow what the plan leaves behind, and name what cannot be mowed.

The cutter is swept along the finished path (a bar of width W, as :mod:`metrics` judges coverage) and
subtracted from the field. Every piece of grass left over larger than :data:`MIN_PIECE_M2` gets cleanup
passes: straight cutting passes laid along the piece (along the nearby field edge, or along the piece's
own long axis), each driven into the piece until the cutter reaches the edge and left by backing out or
driving on (Dubins paths of radius R, forward or in reverse, that stay inside the field). That is how the
corners the turning circle rounds off are squared, and how the lobes, the seams between cells, the gaps
between close obstacles and the wedges at swath ends are mowed.

What no pass can reach is returned as ``unmowed_regions``: area, a reason, and a point inside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry

from backend.planning.geometry import polyline_length, straight
from backend.planning.headland import polygons_of
from backend.planning.metrics import swept, uncut
from backend.planning.route import MAX_REVERSE_M, Router, Start, Way
from backend.planning.swaths import boundary_edges, interval_arrays
from backend.planning.turns import Manoeuvre, Pose
from backend.planning.types import Segment
from protocol.plan_format import Direction

#: pieces of grass smaller than this are not worth a pass (and are not listed)
MIN_PIECE_M2 = 0.5
#: grass narrower than twice this is no piece of its own (and joins no two pieces)
SLIVER_M = 0.01
#: at most this many passes are added (a field that needs more has a planning problem of its own)
MAX_PASSES = 400
#: how far back along a pass's line the approach may join it (in turning radii)
LEAD_IN_R = 8.0
#: a pass must mow at least this much of what is left to be worth driving
MIN_GAIN_M2 = 0.25
#: pieces at least this large are mowed whenever the mower can get there; a smaller one only when the
#: drive to it and along its pass is short for the grass it mows (:data:`WORTH_DRIVE_W`)
MUST_MOW_M2 = 1.0
#: a pass over a small piece is driven when its metres (way in and pass) are at most this many times what
#: mowing the same area takes in a swath (area / W): the weight the planner's objective gives grass left
#: uncut against time driving
WORTH_DRIVE_W = 3.0

#: the longest reverse path the cleanup drives into or out of a corner (m): a little longer than the route's
#: :data:`route.MAX_REVERSE_M`, since in a small lawn the forward way round to a corner is long
MAX_REVERSE_IN_M = 25.0
#: pieces of the path remembered for backing out of a corner, and how many poses back along it are tried
RETREAT_PIECES = 6
RETREAT_STARTS = 3
#: manoeuvres checked at most in looking for a way to one piece (bounds the time a piece out of reach costs)
CHECKS_PER_PIECE = 400
#: starts straight back from where the mower is (one and two turning radii)
BACK_OUT_STARTS = 2
#: pieces wider than this are mowed in squares of this size (m)
CHUNK_M = 16.0

REASON_NARROW = "narrower than the cutter"
REASON_NO_WAY = "no way in with the turning radius"
REASON_THIN = "slivers too thin to be worth a pass"
REASON_LIMIT = "too many pieces"
REASON_NOT_WORTH = "too small for the drive to it"

#: a way onto a pass: (pieces, lead-in start, direction the pass is driven in)
Entry = tuple[Way, NDArray[np.float64], Direction]
#: a straight pass over a piece: (start, end, area mowed, room behind the start, room beyond the end)
Pass = tuple[NDArray[np.float64], NDArray[np.float64], float, float, float]
#: a way onto a pass and the pass: (pieces, lead-in start, direction, start, end)
WayIn = tuple[Way, NDArray[np.float64], Direction, NDArray[np.float64], NDArray[np.float64]]


@dataclass
class Cleanup:
    segments: list[Segment]
    passes: int
    unmowed_regions: list[dict[str, Any]]
    #: the field's area the path with its cleanup passes leaves uncut
    missed_area_m2: float = 0.0
    #: what of the field the path with its cleanup passes leaves uncut
    left: BaseGeometry | None = None


def unmowed(segments: list[Segment], field: BaseGeometry, cut_width: float) -> list[Polygon]:
    """Pieces of ``field`` the path leaves uncut, larger than :data:`MIN_PIECE_M2`, largest first."""
    return _pieces(uncut(segments, field, cut_width))


def _pieces(left: BaseGeometry) -> list[Polygon]:
    """The pieces of ``left``, each apart from the others: slivers a few millimetres wide (a headland
    pass a hair's breadth from the edge) would otherwise join the corners at both ends of an edge."""
    return sorted((p for p in polygons_of(apart(left)) if p.area > MIN_PIECE_M2), key=lambda p: -p.area)


def apart(left: BaseGeometry) -> BaseGeometry:
    """``left`` less its slivers narrower than 2 :data:`SLIVER_M`."""
    return left.buffer(-SLIVER_M, quad_segs=2).buffer(SLIVER_M, quad_segs=2)


class _Cleaner:
    def __init__(self, field: BaseGeometry, cut_width: float, radius: float, roads: list[np.ndarray]) -> None:
        self.w, self.r = cut_width, radius
        self.field = field
        # the cutter centre's region, as the planner checks manoeuvres against it
        self.centre = field.buffer(-(cut_width / 2 - 5e-4), quad_segs=64)
        shapely.prepare(self.centre)
        # what a cutter centred in that region can reach at all (its lateral half width around it)
        self.reach = self.centre.buffer(cut_width / 2 - 2e-3, quad_segs=16)
        self.checks = 0
        self.router = Router(self.ok, radius, roads, inside=self.inside, max_reverse=MAX_REVERSE_IN_M)
        self.roads = roads
        self.field_p = field
        shapely.prepare(self.field_p)
        self.edges = self._edges(field)

    def ok(self, pts: np.ndarray) -> bool:
        """Whether a manoeuvre stays inside; once a piece has used up its :data:`CHECKS_PER_PIECE`,
        nothing is (the piece is then reported as out of reach)."""
        self.checks += 1
        if self.checks > CHECKS_PER_PIECE:
            return False
        return bool(self.centre.contains(shapely.linestrings(pts)))

    def inside(self, pts: np.ndarray) -> bool:
        return bool(shapely.intersects_xy(self.centre, pts[:, 0], pts[:, 1]).all())

    @staticmethod
    def _edges(field: BaseGeometry) -> np.ndarray:
        rows = []
        for poly in polygons_of(field):
            for ring in [poly.exterior, *poly.interiors]:
                c = np.asarray(ring.coords)
                rows.append(np.hstack([c[:-1], c[1:]]))
        return np.vstack(rows) if rows else np.empty((0, 4))

    # -- candidate passes -------------------------------------------------------------------------
    def _bearings(self, piece: BaseGeometry) -> list[tuple[float, list[np.ndarray]]]:
        """Directions worth a pass over ``piece``, each with points of the field edges along it: the
        edges it touches (longest first), then its own long axis."""
        out: list[tuple[float, np.ndarray | None]] = []
        near = piece.buffer(self.w / 2)
        e = self.edges
        if len(e):
            x0, y0, x1, y1 = near.bounds
            box = (
                (np.maximum(e[:, 0], e[:, 2]) >= x0)
                & (np.minimum(e[:, 0], e[:, 2]) <= x1)
                & (np.maximum(e[:, 1], e[:, 3]) >= y0)
                & (np.minimum(e[:, 1], e[:, 3]) <= y1)
            )
            e = e[box]
        if len(e):
            segs = shapely.linestrings(np.stack([e[:, :2], e[:, 2:]], axis=1))
            lens = np.asarray(shapely.length(shapely.intersection(segs, near)))
            for i in np.argsort(-lens, kind="stable")[:8]:
                if lens[i] < 0.2:
                    break
                out.append((math.atan2(e[i, 3] - e[i, 1], e[i, 2] - e[i, 0]), e[i, :2]))
        rect = piece.minimum_rotated_rectangle
        if isinstance(rect, Polygon):
            c = np.asarray(rect.exterior.coords)
            a, b = c[1] - c[0], c[2] - c[1]
            long_side = a if np.hypot(*a) >= np.hypot(*b) else b
            out.append((math.atan2(long_side[1], long_side[0]), None))
        unique: list[tuple[float, list[np.ndarray]]] = []
        for h, at in out:
            for u, hugs in unique:
                if abs(math.remainder(h - u, math.pi)) <= math.radians(3):
                    if at is not None:
                        hugs.append(at)
                    break
            else:
                unique.append((h % math.pi, [] if at is None else [at]))
        return unique

    def _passes(
        self, target: BaseGeometry, window: BaseGeometry, heading: float, hugs: list[np.ndarray]
    ) -> list[Pass]:
        """Straight passes at ``heading`` over ``target``: (start, end, area mowed, room behind the start,
        room beyond the end), the cutter centre inside the field, each from the first to the last point
        of ``target`` it can cut. Lines are laid across the target every quarter of W, and at W/2 from
        the field edges along ``heading`` (``hugs``: a point on each), which is as close as they get."""
        d = np.array([math.cos(heading), math.sin(heading)])
        n = np.array([-d[1], d[0]])
        pts = shapely.get_coordinates(target)
        u = pts @ n
        s = pts @ d
        lo, hi = float(u.min()), float(u.max())
        half = self.w / 2
        step = self.w / 4 if target.area < 5.0 else self.w / 2  # finer over small pieces: few lines
        offsets = set(np.arange(lo + 0.05 - half, hi + half - 0.05, step).tolist())
        offsets |= {lo + half, hi - half}
        for p in hugs:
            for side in (-1.0, 1.0):
                off = float(p @ n) + side * (half + 1e-3)
                if lo - half < off < hi + half:
                    offsets.add(off)
        span = (float(s.min()) - 4 * self.r - self.w, float(s.max()) + 4 * self.r + self.w)
        offs = np.array(sorted(offsets))
        # the lines' runs inside the window: its edges in the (across, along) frame of the heading, every
        # line's crossings solved at once (eq. (5)) instead of one polygon intersection per line
        e = boundary_edges(window)
        frame = np.column_stack([e[:, :2] @ n, e[:, :2] @ d, e[:, 2:] @ n, e[:, 2:] @ d])
        k, ya, yb = interval_arrays(frame, offs)
        ya, yb = np.maximum(ya, span[0]), np.minimum(yb, span[1])
        keep = yb - ya > 3e-3
        k, ya, yb = k[keep], ya[keep], yb[keep]
        if not len(k):
            return []
        base = offs[k, None] * n
        bars = np.stack([base + ya[:, None] * d, base + yb[:, None] * d], axis=1)
        runs = np.asarray(shapely.linestrings(bars))
        shapely.prepare(target)
        runs = runs[shapely.dwithin(target, runs, half)]  # the bar of a run farther off cuts nothing
        if not len(runs):
            return []
        cuts = shapely.intersection(shapely.buffer(runs, half, cap_style="flat"), target)
        areas = shapely.area(cuts)
        out = []
        for run, cut, area in zip(runs, cuts, areas, strict=True):
            if area < MIN_GAIN_M2:
                continue
            # from the first to the last point of the target the bar touches, within the run (kept 1 mm
            # inside its ends, which lie on the boundary of the centre region)
            c = shapely.get_coordinates(run)
            a0, a1 = float(c[0] @ d), float(c[-1] @ d)
            lo, hi = min(a0, a1) + 1e-3, max(a0, a1) - 1e-3
            cs = shapely.get_coordinates(cut) @ d
            s0 = min(max(lo, float(cs.min())), hi)
            s1 = max(min(hi, float(cs.max())), s0)
            origin = c[0] - a0 * d
            out.append((origin + s0 * d, origin + s1 * d, float(area), s0 - lo, hi - s1))
        return out

    def candidates(self, target: BaseGeometry) -> list[Pass]:
        """Every pass over ``target`` (see :meth:`_passes`) at the directions worth one, the one that mows
        most first."""
        x0, y0, x1, y1 = target.bounds
        grow = 4 * self.r + 3 * self.w  # the centre region near the piece: what passes may use
        window = shapely.clip_by_rect(self.centre, x0 - grow, y0 - grow, x1 + grow, y1 + grow)
        cands = [p for hd, hugs in self._bearings(target) for p in self._passes(target, window, hd, hugs)]
        cands.sort(key=lambda p: -p[2])
        return cands

    # -- driving ----------------------------------------------------------------------------------
    def _direct(self, starts: list[Start], p0: np.ndarray, p1: np.ndarray, room: float) -> Entry | None:
        """A Dubins path from one of ``starts`` ((pieces backed out, pose)) onto the pass p0 -> p1, driven
        forward or in reverse facing back, joining its line up to ``room`` metres before p0:
        (pieces, lead-in start, direction) or None."""
        d = p1 - p0
        length = float(np.hypot(*d))
        h = math.atan2(d[1], d[0]) if length > 1e-9 else starts[0][1][2]
        u = np.array([math.cos(h), math.sin(h)])
        leads = [b for b in (0.0, 2.0, 8.0, LEAD_IN_R * self.r) if b <= room + 1e-9]
        ways: tuple[tuple[Direction, float], ...] = (("forward", h), ("reverse", h + math.pi))
        for back_pieces, pose in starts:
            for direction, body in ways:
                for back in leads:
                    g = p0 - back * u
                    m = self._dubins(pose, Pose(float(g[0]), float(g[1]), body))
                    if m is not None:
                        return back_pieces + m.pieces, g, direction
        return None

    def _backed_out(self, pose: Pose) -> list[Start]:
        """Starts one and two turning radii straight back from ``pose``, where they are inside."""
        out: list[Start] = []
        for k in (1.0, 2.0)[:BACK_OUT_STARTS]:
            x, y, h = pose
            line = straight(x, y, h, -k * self.r)
            if self.ok(line):
                out.append(([(line, "reverse")], Pose(float(line[-1, 0]), float(line[-1, 1]), h)))
        return out

    def _dubins(self, p: Pose, q: Pose) -> Manoeuvre | None:
        """:meth:`Router.direct`, skipped when the chord from p to q leaves the field (a direct path
        of radius R then all but never fits)."""
        if not self.field_p.contains(shapely.linestrings([p[:2], q[:2]])):
            return None
        return self.router.direct(p, q)

    def _via_road(self, pose: Pose, goal: Pose) -> Way | None:
        """:meth:`Router.via_road`, its ways on and off checked as :meth:`_dubins` checks them."""
        return self.router.via_road(pose, goal, self._dubins)

    def _routed(self, starts: list[Start], p0: np.ndarray, p1: np.ndarray, room: float) -> Entry | None:
        """Through a road waypoint, or after a straight out of a corner, onto the pass p0 -> p1 (joining
        its line as far back as ``room`` allows, or at p0)."""
        d = p1 - p0
        h = math.atan2(d[1], d[0]) if float(np.hypot(*d)) > 1e-9 else starts[0][1][2]
        u = np.array([math.cos(h), math.sin(h)])
        backs = sorted({min(room, LEAD_IN_R * self.r), 0.0}, reverse=True)
        ways: tuple[tuple[Direction, float], ...] = (("forward", h), ("reverse", h + math.pi))
        for back_pieces, pose in starts[:2]:
            for direction, body in ways:
                for back in backs:
                    g = p0 - back * u
                    goal = Pose(float(g[0]), float(g[1]), body)
                    m = self.router.connect(pose, goal, tries=6)
                    if m is not None:
                        return back_pieces + m.pieces, g, direction
                    road = self._via_road(pose, goal)
                    if road is not None:
                        return back_pieces + road, g, direction
        return None

    def _way_in(self, starts: list[Start], cands: list[Pass]) -> WayIn | None:
        """The first of the best passes that can be reached: (pieces, lead start, direction, a, b)."""
        top = cands[:4]
        # the best pass: the shortest way in from where the mower is or straight back from there (a
        # corner is left by backing out straight and turning onto the next edge, not by a loop round);
        # else the first way in from further back along the path
        found: list[tuple[float, WayIn]] = []
        p0, p1, _, room0, room1 = top[0]
        near = starts[: 1 + BACK_OUT_STARTS]  # where it is, and straight back from there
        for a, b, room in ((p0, p1, room0), (p1, p0, room1)):
            for start in near:
                way = self._direct([start], a, b, room)
                if way is not None:
                    found.append((sum(polyline_length(pts) for pts, _ in way[0]), (*way, a, b)))
        if found:
            return min(found, key=lambda f: f[0])[1]
        for p0, p1, _, room0, room1 in top:
            for a, b, room in ((p0, p1, room0), (p1, p0, room1)):
                way = self._direct(starts[len(near) :] if p0 is top[0][0] else starts, a, b, room)
                if way is not None:
                    return (*way, a, b)
        for p0, p1, _, room0, room1 in top[:1]:
            for a, b, room in ((p0, p1, room0), (p1, p0, room1)):
                way = self._routed(starts, a, b, room)
                if way is not None:
                    return (*way, a, b)
        return None

    def run(self, segments: list[Segment], pieces: list[Polygon]) -> Cleanup:
        out = list(segments)
        last = next((s for s in reversed(out) if len(s.coords) > 1), None)
        if last is None:
            return Cleanup(out, 0, [])
        pose = _end_pose(last)
        # the path driven so far, which the mower can always drive back along out of a corner
        trail: Way = [(sg.coords, sg.direction) for sg in out[-RETREAT_PIECES:]]
        todo = list(pieces)
        regions: list[dict[str, Any]] = []
        passes = 0
        while todo:
            here = shapely.Point(pose[0], pose[1])
            piece = todo.pop(int(np.argmin(shapely.distance(np.array(todo, dtype=object), here))))
            if _split_large(piece, todo):
                continue
            way = self._way_to(piece, here, pose, trail, passes)
            if isinstance(way, str):
                regions.append(_region(piece, way))  # why the piece stays uncut
                continue
            mowed, drove_pass = self._drive(way, out, trail)
            passes += drove_pass
            pose = _end_pose(out[-1])
            del trail[:-RETREAT_PIECES]
            rest = piece.difference(mowed)
            todo.extend(p for p in polygons_of(rest) if p.area > MIN_PIECE_M2)
        return Cleanup(out, passes, regions)

    def _way_to(
        self, piece: Polygon, here: shapely.Point, pose: Pose, trail: Way, passes: int
    ) -> WayIn | str:
        """The way in to the best pass over ``piece`` from ``pose``, or the reason it is left uncut."""
        target = piece.intersection(self.reach)
        if target.area < MIN_PIECE_M2:
            return REASON_NARROW
        if passes >= MAX_PASSES:
            return REASON_LIMIT
        cands = self.candidates(target)
        if not cands:
            return REASON_THIN
        worth = WORTH_DRIVE_W * cands[0][2] / self.w  # metres the best pass over it is worth
        if piece.area < MUST_MOW_M2 and float(target.distance(here)) > worth:
            return REASON_NOT_WORTH  # farther off than that
        starts = [([], pose), *self._backed_out(pose), *_retreats(trail)]
        self.checks = 0
        way = self._way_in(starts, cands)
        if way is None:
            return REASON_NO_WAY
        pieces_in, lead, _, _, b = way
        if piece.area < MUST_MOW_M2 and not self._worth(piece, pieces_in, lead, b):
            return REASON_NOT_WORTH
        return way

    def _drive(self, way: WayIn, out: list[Segment], trail: Way) -> tuple[BaseGeometry, int]:
        """Drive ``way`` in and its pass: appended to ``out`` and ``trail``. Returns what it mows and
        whether there was a pass to count (1) or none of any length (0)."""
        pieces_in, lead, direction, a, b = way
        for pts, dirn in pieces_in:
            out.append(Segment(pts, "transit", dirn, cutting=False))
            trail.append((pts, dirn))
        line: NDArray[np.float64] | None  # None: a pass of no length
        line = np.vstack([lead, b]) if np.hypot(*(lead - a)) > 1e-9 else np.vstack([a, b])
        if np.hypot(*(line[-1] - line[0])) < 1e-6:
            # a pass of no length: the cutter reaches the piece where the approach ends
            return shapely.Point(lead).buffer(self.w / 2), 0
        out.append(Segment(line, "swath", direction, cutting=True))
        trail.append((line, direction))
        return LineString(line).buffer(self.w / 2, cap_style="flat"), 1

    def _worth(self, piece: Polygon, way: Way, lead: np.ndarray, end: np.ndarray) -> bool:
        """Whether the way in and the pass from ``lead`` to ``end`` are short for what the pass mows."""
        drive = sum(polyline_length(pts) for pts, _ in way) + float(np.hypot(*(end - lead)))
        bar = LineString([lead, end]).buffer(self.w / 2, cap_style="flat") if drive > 0 else None
        gain = float(piece.intersection(bar).area) if bar is not None else 0.0
        return drive <= WORTH_DRIVE_W * gain / self.w


#: the cleanup stage of one field, as :func:`cleaner_for` makes it (its router serves the edge passes too)
Cleaner = _Cleaner


def _split_large(piece: Polygon, todo: list[Polygon]) -> bool:
    """A piece larger than :data:`CHUNK_M` across is cut into squares of that size (added to ``todo``);
    passes reach only so far from where they start, and small pieces keep the geometry cheap."""
    x0, y0, x1, y1 = piece.bounds
    if max(x1 - x0, y1 - y0) <= CHUNK_M + 1e-6:  # a square cut out is not cut again
        return False
    xs = np.arange(x0, x1, CHUNK_M)
    ys = np.arange(y0, y1, CHUNK_M)
    boxes = [shapely.box(x, y, x + CHUNK_M, y + CHUNK_M) for x in xs for y in ys]
    parts = shapely.intersection(np.array(boxes, dtype=object), piece)
    todo.extend(q for part in parts for q in polygons_of(part) if q.area > MIN_PIECE_M2)
    return True


def _retreats(trail: Way) -> list[Start]:
    """(pieces driven back, pose reached) at the starts of the last pieces of ``trail``, newest first:
    every piece is drivable the other way round, so the way back is always clear. No further back than
    :data:`route.MAX_REVERSE_M` of driving in reverse: a retreat is a short manoeuvre too."""
    back: Way = []
    out: list[Start] = []
    backwards = 0.0
    for pts, direction in trail[::-1]:
        if len(pts) < 2:
            continue
        if direction != "reverse":
            backwards += polyline_length(pts)
            if backwards > MAX_REVERSE_M:
                break
        back.append((pts[::-1].copy(), "forward" if direction == "reverse" else "reverse"))
        h = math.atan2(pts[1, 1] - pts[0, 1], pts[1, 0] - pts[0, 0])
        h += math.pi if direction == "reverse" else 0.0
        out.append((list(back), Pose(float(pts[0, 0]), float(pts[0, 1]), h)))
    return out[:RETREAT_STARTS]


def _end_pose(seg: Segment) -> Pose:
    c = seg.coords
    h = math.atan2(c[-1, 1] - c[-2, 1], c[-1, 0] - c[-2, 0])
    return Pose(float(c[-1, 0]), float(c[-1, 1]), h + (math.pi if seg.direction == "reverse" else 0.0))


def _region(piece: BaseGeometry, reason: str) -> dict[str, Any]:
    p = piece.representative_point()
    return {"area_m2": round(float(piece.area), 3), "reason": reason, "at": [float(p.x), float(p.y)]}


def clean_up(
    segments: list[Segment],
    field: BaseGeometry,
    cut_width: float,
    radius: float,
    left: BaseGeometry | None = None,
    cleaner: _Cleaner | None = None,
) -> Cleanup:
    """``segments`` with cleanup passes appended for every reachable piece of grass they leave uncut
    (``left``, if the caller has swept them already; ``cleaner``, if it has one for this field)."""
    if left is None:
        left = uncut(segments, field, cut_width)
    pieces = _pieces(left)
    if not pieces:
        return Cleanup(list(segments), 0, [], float(left.area), left)
    cleaner = cleaner or cleaner_for(segments, field, cut_width, radius)
    done = cleaner.run(segments, pieces)
    done.left = left.difference(swept(done.segments[len(segments) :], cut_width))
    done.missed_area_m2 = float(done.left.area)
    return done


def cleaner_for(segments: list[Segment], field: BaseGeometry, cut_width: float, radius: float) -> _Cleaner:
    """The cleanup stage for ``field``, with the closed headland loops of ``segments`` as its roads."""
    roads = [s.coords for s in segments if s.kind == "headland" and len(s.coords) > 3]
    roads = [r for r in roads if np.hypot(*(r[-1] - r[0])) < 1e-6]
    return _Cleaner(field, cut_width, radius, roads)
