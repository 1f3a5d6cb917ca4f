"""Edge passes: the band along the boundary that a body wider than its deck keeps the cutter out of.

:func:`footprint.planning_region` keeps the cutter ``rho - W/2`` farther from every edge than the deck
alone needs, so that the body stays inside in any pose, turning included. Driven straight along an edge,
the body needs only its own half width on the edge's side: the cutter can run at that half width (plus
:data:`EDGE_GAP_M`) from the edge, and its outer side reaches the edge to within the body's overhang
beyond the deck. :func:`edge_passes` adds such a pass along every boundary and obstacle edge where the
band is still uncut:

- the pass line at the offset ``c`` from the edge, clipped to where the body, aligned with it, is inside
  the field (at a corner the body's nose or tail touches the next edge);
- a way in: a transit (:class:`route.Router`, in the region where any pose keeps the body inside) to a
  pose on an inner line parallel to the pass, then an S-shift of a wide radius backed into the start of
  the pass (the body ends aligned with it, which a forward shift would not: the body lags the cutter);
- the pass, forward, cutting; then straight back along it and a forward S-shift out onto the inner line.

Every such chain is checked with the body sweep (:func:`footprint.sweep`); offsets and radii are tried
from the tightest, and a chain that fits nowhere is left out. The strip between the edge and the
cutter's reach stays uncut: :func:`reach_band` is what the plan's ``unmowed_regions`` name for it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from backend.planning import parallel
from backend.planning.cleanup import Cleaner, cleaner_for
from backend.planning.headland import polygons_of
from backend.planning.reverse import MAX_REVERSE_RUN_M, longest_reverse_run
from backend.planning.route import Router
from backend.planning.turns import Manoeuvre, Pose, s_curve, s_curve_length
from backend.planning.types import PlanParams, Segment

#: extra offsets (m) beyond the body's half width tried for a pass, tightest first
EDGE_GAPS_M = (0.01, 0.03, 0.06, 0.1)
#: radii of the S-shift onto and off a pass, in planned turning radii, widest first (a wide shift swings
#: the body little)
SHIFT_RADII = (8.0, 4.0, 2.0)
#: how far beyond the deck region's edge the inner line lies (m)
INNER_GAP_M = 0.02
#: edges and passes shorter than this are not worth a pass (m)
MIN_PASS_M = 1.0
#: a pass must mow at least this much (m2) of what is still uncut
MIN_GAIN_M2 = 0.5
#: the body is placed this often along a candidate line (m)
STATION_M = 0.25
#: ways to a pass looked for at most, each from another place
MAX_TRIES = 2
#: how far a pass line may run on beyond its edge's ends (a reflex corner, a curved boundary) (m)
EXTEND_M = 3.0


@dataclass(frozen=True)
class Body:
    """The body's reach from the cutter: to the right, to the left, ahead and behind (m)."""

    right: float
    left: float
    ahead: float
    behind: float

    @classmethod
    def of(cls, outline: np.ndarray, offset: float) -> Body:
        return cls(
            right=float(-outline[:, 1].min()),
            left=float(outline[:, 1].max()),
            ahead=float(outline[:, 0].max() - offset),
            behind=float(offset - outline[:, 0].min()),
        )

    def side(self, w: float) -> float:
        """How far the body reaches beyond the deck on its narrower side."""
        return min(self.right, self.left) - w / 2


def reach_band(whole: BaseGeometry, params: PlanParams, outline: np.ndarray) -> BaseGeometry:
    """The strip along every edge that no cutter pass reaches: as wide as the body overhangs the deck on
    its narrower side (empty when the deck is as wide as the body)."""
    over = Body.of(outline, params.reference_offset_m).side(params.cut_width_m)
    if over <= 1e-3:
        return Polygon()
    return whole.difference(whole.buffer(-(over + EDGE_GAPS_M[0] + 1e-3)))


@dataclass
class Chain:
    """One edge pass and its ways on and off: the pose the transit must reach, then the segments."""

    start: Pose
    segments: list[Segment]
    strip: BaseGeometry  # what the pass mows


class EdgePlanner:
    """Lays edge passes over ``whole`` for a plan made in ``room`` (the field less the body margin)."""

    def __init__(
        self,
        whole: BaseGeometry,
        room: BaseGeometry,
        params: PlanParams,
        outline: np.ndarray,
        margin: float,
        body_ok: Callable[[list[Segment]], bool],
        shareable: bool = False,
    ) -> None:
        """``shareable``: ``body_ok`` is :func:`footprint.body_check`'s, which a worker process can make
        again (then candidates may be made there)."""
        self.whole, self.p, self.outline = whole, params, outline
        self.room, self.margin = room, margin
        self.shareable = shareable
        self.w, self.r, self.d = params.cut_width_m, params.turn_radius, params.reference_offset_m
        self.body = Body.of(outline, self.d)
        self.body_ok = body_ok
        self.inner_at = margin + self.w / 2  # where the deck region begins, from the field's edge
        # where the cutter may be in any pose (the body then inside): the planned region less W/2
        self.deck_region = room.buffer(-(self.w / 2 - 5e-4), quad_segs=16)
        shapely.prepare(self.deck_region)
        self.deck_ok = whole.buffer(-(self.w / 2 - 5e-4), quad_segs=16)  # the cutter W/2 from every edge
        shapely.prepare(self.deck_ok)
        shapely.prepare(self.whole)

    def lines(self) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """Every edge of the field with the field on its left: (start, end, length)."""
        out = []
        for poly in polygons_of(self.whole):
            poly = orient(poly, 1.0)  # exterior anticlockwise, holes clockwise: the field on the left
            for ring in [poly.exterior, *poly.interiors]:
                c = np.asarray(ring.coords)
                for a, b in itertools.pairwise(c):
                    length = float(np.hypot(*(b - a)))
                    if length >= MIN_PASS_M:
                        out.append((a, b, length))
        return out

    def _placed(self, cutter: np.ndarray, heading: float) -> np.ndarray:
        """The body outline with its cutter at each of ``cutter`` (N, 2), aligned with ``heading``."""
        c, s = math.cos(heading), math.sin(heading)
        rear = cutter - self.d * np.array([c, s])
        px, py = self.outline[:, 0], self.outline[:, 1]
        xs = rear[:, :1] + c * px - s * py
        ys = rear[:, 1:] + s * px + c * py
        return np.asarray(shapely.polygons(np.stack([xs, ys], axis=-1)))

    def _run(self, a: np.ndarray, u: np.ndarray, length: float, heading: float) -> tuple[float, float] | None:
        """Stations (along ``u`` from ``a``) of the longest stretch of the line where the aligned body
        is inside the field, overlapping the edge's own stretch [0, length]."""
        s = np.arange(-EXTEND_M, length + EXTEND_M + 1e-9, STATION_M)
        cutter = a + s[:, None] * u
        bodies = self._placed(cutter, heading)
        # the body inside, and the deck's disc (the planner's own footprint constraint) too
        inside = shapely.contains(self.whole, bodies) & shapely.contains_xy(
            self.deck_ok, cutter[:, 0], cutter[:, 1]
        )
        best: tuple[float, float] | None = None
        k = 0
        while k < len(s):
            if not inside[k]:
                k += 1
                continue
            j = k
            while j + 1 < len(s) and inside[j + 1]:
                j += 1
            lo, hi = float(s[k]), float(s[j])
            if (
                hi > 0
                and lo < length
                and hi - lo >= MIN_PASS_M
                and (best is None or hi - lo > best[1] - best[0])
            ):
                best = (lo, hi)
            k = j + 1
        return best

    def band(self, a: np.ndarray, b: np.ndarray, length: float) -> BaseGeometry:
        """The strip a pass along the edge a -> b at the tightest offset would mow."""
        e = (b - a) / length
        n = np.array([-e[1], e[0]])
        c = min(self.body.right, self.body.left) + EDGE_GAPS_M[0]
        return LineString([a + c * n, b + c * n]).buffer(self.w / 2, cap_style="flat")

    def chains(self, a: np.ndarray, b: np.ndarray, length: float) -> Chain | None:
        """The pass along the edge a -> b (field on its left) with its ways on and off, the body kept
        inside: the tightest offset and the widest S-shift that fit."""
        e = (b - a) / length
        n = np.array([-e[1], e[0]])  # into the field
        # driven along e the edge is on the right; against it, on the left: the narrower side nearer
        along = self.body.right <= self.body.left
        u = e if along else -e
        half = self.body.right if along else self.body.left
        heading = math.atan2(u[1], u[0])
        left_of = np.array([-u[1], u[0]])
        inward = 1.0 if float(left_of @ n) > 0 else -1.0
        for gap in EDGE_GAPS_M:
            c = half + gap
            shift = self.inner_at + INNER_GAP_M - c
            if shift <= 0:
                return None  # the deck region already reaches this line: nothing to add
            origin = (a if along else b) + c * n
            run = self._run(origin, u, length, heading)
            if run is None:
                continue
            lo, hi = run
            p0, p1 = origin + lo * u, origin + hi * u
            room = float(np.hypot(*(p1 - p0))) - 2 * self.d  # what the shift off may take of the pass
            for k in SHIFT_RADII:
                if s_curve_length(shift, k * self.r) > room:
                    continue  # too short a pass for a shift this wide
                chain = self._chain(p0, p1, heading, inward * shift, k * self.r)
                if chain is not None:
                    return chain
        return None

    def _chain(
        self, p0: np.ndarray, p1: np.ndarray, heading: float, lateral: float, radius: float
    ) -> Chain | None:
        """In by a reverse S-shift ending at ``p0``, the pass to ``p1``, back along it and out by a
        forward S-shift; None if the body would leave the field or the shifts do not fit the pass."""
        pass_len = float(np.hypot(*(p1 - p0)))
        out_in = s_curve(Pose(float(p0[0]), float(p0[1]), heading), lateral, radius).points()
        shift_len = float(np.hypot(*(out_in[-1] - out_in[0])))
        back = min(pass_len, shift_len + 2 * self.d)
        if back < shift_len:
            return None
        entry = out_in[::-1].copy()  # backed in along the S: the body ends aligned with the pass
        u = np.array([math.cos(heading), math.sin(heading)])
        q = p1 - back * u
        line, turn = np.vstack([p0, p1]), np.vstack([p1, q])  # straights: their two ends
        leave = s_curve(Pose(float(q[0]), float(q[1]), heading), lateral, radius).points()
        start = Pose(float(entry[0, 0]), float(entry[0, 1]), heading)
        end = leave[-1]
        if not (self._in_room(entry[0]) and self._in_room(end)):
            return None
        segs = [
            Segment(entry, "transit", "reverse", cutting=False),
            Segment(line, "swath", "forward", cutting=True),
            Segment(turn, "transit", "reverse", cutting=False),
            Segment(leave, "transit", "forward", cutting=False),
        ]
        if not self.body_ok(segs):
            return None
        strip = LineString(line).buffer(self.w / 2, cap_style="flat")
        return Chain(start, segs, strip)

    def _in_room(self, pt: np.ndarray) -> bool:
        """Whether the cutter at ``pt`` is in the deck region (any pose keeps the body inside)."""
        return bool(shapely.contains_xy(self.deck_region, float(pt[0]), float(pt[1])))


def edge_passes(
    segments: list[Segment],
    whole: BaseGeometry,
    room: BaseGeometry,
    params: PlanParams,
    outline: np.ndarray,
    margin: float,
    left: BaseGeometry,
    body_ok: Callable[[list[Segment]], bool],
    shareable: bool = False,
) -> tuple[list[Segment], BaseGeometry, int]:
    """``segments`` with edge passes appended over what of ``left`` (the field's uncut ground) lies in
    the band along the edges; the ground still uncut; the number of passes. The nearest pass next, each
    reached by a transit inside the deck region (``room``), the body checked by ``body_ok``
    (``shareable``: it is :func:`footprint.body_check`'s, and the candidates may be made in a worker)."""
    planner = EdgePlanner(whole, room, params, outline, margin, body_ok, shareable)
    cleaner = cleaner_for(segments, room, params.cut_width_m, params.turn_radius)
    forward = Router(cleaner.ok, cleaner.r, cleaner.roads, inside=cleaner.inside, max_reverse=0.0)
    edges = planner.lines()
    # the band each edge's pass would mow, to pass over edges whose band is cut already
    bands = np.array([planner.band(a, b, length) for a, b, length in edges], dtype=object)
    if not len(bands):
        return list(segments), left, 0
    # what is left in each band (clipped to the band's box first: the field's uncut ground is one large
    # geometry, and a small one's intersection with it is then cheap), kept up to date where a pass mows
    local = np.array(
        [shapely.intersection(b, shapely.clip_by_rect(left, *b.bounds)) for b in bands], dtype=object
    )
    gains = np.asarray(shapely.area(local), dtype=float)
    tree = shapely.STRtree(bands)
    chains = _chains_ahead(planner, edges, [k for k in range(len(edges)) if gains[k] >= MIN_GAIN_M2])
    tries: dict[int, int] = {}  # ways looked for to each pass, from different places
    strips: list[BaseGeometry] = []
    out = list(segments)
    added = 0
    todo = list(range(len(edges)))
    while todo and out:
        todo = [k for k in todo if gains[k] >= MIN_GAIN_M2]
        pose = _end_pose(out[-1])
        here = shapely.Point(pose[0], pose[1])
        near = np.asarray(shapely.distance(bands[todo], here), dtype=float)
        todo = [todo[i] for i in np.argsort(near, kind="stable")]
        for k in todo:
            if k not in chains:
                chains[k] = planner.chains(*edges[k])
            chain = chains[k]
            if chain is None or tries.get(k, 0) >= MAX_TRIES:
                continue
            touched = tree.query(chain.strip)
            if _gain(chain.strip, local[touched]) < MIN_GAIN_M2:
                continue
            tries[k] = tries.get(k, 0) + 1
            way = _way_to(out, chain, pose, cleaner, forward)
            if way is None:
                continue
            out.extend(way)
            out.extend(chain.segments)
            local[touched] = shapely.difference(local[touched], chain.strip)
            gains[touched] = shapely.area(local[touched])
            strips.append(chain.strip)
            added += 1
            todo.remove(k)
            break
        else:
            break
    return out, left.difference(shapely.union_all(strips)) if strips else left, added


Line = tuple[np.ndarray, np.ndarray, float]


def _chains_ahead(planner: EdgePlanner, edges: list[Line], wanted: list[int]) -> dict[int, Chain | None]:
    """The chains of the ``wanted`` edges made before the passes are ordered, shared with the planner's
    worker process (:func:`parallel.shared_map`), when there are many; else none (each is made when it
    is first asked for). A chain depends on its edge and the field alone, so it is the same either way."""
    if len(wanted) < parallel.SHARE_MIN_ITEMS or not planner.shareable:
        return {}
    lines = [edges[k] for k in wanted]
    made = parallel.shared_map(
        lines,
        lambda part: [planner.chains(*line) for line in part],
        _chains_in_worker,
        (planner.whole, planner.room, planner.p, planner.outline, planner.margin),
    )
    return dict(zip(wanted, made, strict=True))


def _chains_in_worker(
    whole: BaseGeometry,
    room: BaseGeometry,
    params: PlanParams,
    outline: np.ndarray,
    margin: float,
    lines: list[Line],
) -> list[Chain | None]:
    """:meth:`EdgePlanner.chains` of ``lines`` in a worker process, the body checked as the planner
    checks it (:func:`footprint.body_check`)."""
    from backend.planning.footprint import body_check

    planner = EdgePlanner(whole, room, params, outline, margin, body_check(whole, params))
    return [planner.chains(*line) for line in lines]


def _gain(strip: BaseGeometry, pieces: np.ndarray) -> float:
    """What a pass's strip mows of the bands' uncut ``pieces`` (which overlap where bands do)."""
    if not len(pieces):
        return 0.0
    return float(shapely.area(shapely.intersection(strip, shapely.union_all(pieces))))


def _way_to(
    out: list[Segment], chain: Chain, pose: Pose, cleaner: Cleaner, forward: Router
) -> list[Segment] | None:
    """A transit from ``pose`` to the start of ``chain`` after which the backing into the pass keeps the
    run of reverse driving to :data:`reverse.MAX_REVERSE_RUN_M`: the cleanup's router, else forward only."""
    for router in (cleaner.router, forward):
        cleaner.checks = 0
        way = router.connect(pose, chain.start) or router.escape(pose, chain.start)
        if way is None:
            continue
        segs = _transit(way)
        if longest_reverse_run(out[-3:] + segs + chain.segments[:1]) <= MAX_REVERSE_RUN_M + 1e-6:
            return segs
    return None


def _transit(m: Manoeuvre) -> list[Segment]:
    return [Segment(pts, "transit", d, cutting=False) for pts, d in m.pieces if len(pts) > 1]


def _end_pose(seg: Segment) -> Pose:
    c = seg.coords
    h = math.atan2(c[-1, 1] - c[-2, 1], c[-1, 0] - c[-2, 0])
    return Pose(float(c[-1, 0]), float(c[-1, 1]), h + (math.pi if seg.direction == "reverse" else 0.0))
