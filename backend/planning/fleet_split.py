"""One field, several mowers: the field cut into one region per mower, balanced by mowing time.

The field is cut by lines parallel to one direction (by default its long axis, so that each region keeps
swaths as long as the field's) into slabs stacked across it, one per mower. Where the cuts go is found by
bisection on the area below a cut: each mower's slab gets the share of the field that makes the mowers'
times equal, time being area times the mower's rate (seconds per square metre). The first rates come from
each mower's deck and speed (``1 / (W v)``); each region is then planned in full for its mower's profile
(:func:`backend.planning.plan_field`), the planned times give each mower's real rate on its region, and
the cuts are placed again with those rates (``rounds`` times). The split with the shortest makespan wins.

Adjacent regions overlap: each reaches past its cut by half the margin plus how far its body reaches
beyond its deck (a mower keeps its whole body in its region, so its deck stops that far short of the
region's edge), so the decks of neighbours overlap by at least ``margin_m`` and no strip is left
between them. Outside those overlaps the regions are disjoint.

When the mowers' positions are known, the slabs are given to the mowers in the order that makes the way
from each mower to its region shortest. See docs/ARCHITECTURE.md (planning, fleet plans).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import MultiPolygon, Point, Polygon, box
from shapely.geometry.base import BaseGeometry

from backend.planning.fleet_schedule import (
    DEFAULT_SAFETY_DISTANCE_M,
    Driver,
    Schedule,
    schedule,
)
from backend.planning.metrics import swept
from backend.planning.planner import plan_field
from backend.planning.types import Plan, PlanningError, PlanParams
from backend.planning.validate import check_field

MAX_MOWERS = 16
DEFAULT_MARGIN_M = 0.5
#: pieces of a region smaller than this (slivers a cut leaves at a jagged edge) go to no mower's plan
MIN_PIECE_M2 = 0.5
BISECTION_STEPS = 60
#: permutations tried when matching mowers to slabs by distance (N! of them; beyond, the given order)
MAX_PERMUTED = 6

#: plans a region for a mower's parameters; the third argument: the ground that gets no edge passes
Planner = Callable[[BaseGeometry, PlanParams, BaseGeometry], Plan]


@dataclass(frozen=True)
class Member:
    """A mower of the fleet plan: its planner parameters and, when known, where it stands (local m)."""

    params: PlanParams
    position: tuple[float, float] | None = None


@dataclass
class Region:
    """One mower's part: ``member`` indexes the members given, ``core`` is its slab of the field
    without the overlaps, ``region`` what it plans and mows (the core and its overlaps)."""

    member: int
    core: BaseGeometry
    region: BaseGeometry
    plan: Plan

    @property
    def est_duration_s(self) -> float:
        return float(self.plan.stats.get("est_duration_s", 0.0))

    @property
    def start(self) -> tuple[float, float]:
        """Where its plan begins."""
        first = next(s for s in self.plan.segments if len(s.coords))
        return float(first.coords[0][0]), float(first.coords[0][1])


@dataclass
class FleetSplit:
    """The regions in slab order across the field, and the figures of the whole."""

    regions: list[Region]
    cut_bearing_deg: float  # the cut lines' compass bearing (clockwise from north)
    margin_m: float
    field_area_m2: float
    predicted_missed_fraction: float
    rounds: list[float] = field(default_factory=list)  # makespan of each split tried
    #: when and which way each region is driven so that no two mowers meet (:mod:`.fleet_schedule`),
    #: with the forecast closest approach of two mowers' bodies
    schedule: Schedule | None = None

    @property
    def closest_approach_m(self) -> float | None:
        return None if self.schedule is None else self.schedule.closest_approach_m

    def start_delay_s(self, region: Region) -> float:
        """How long after the fleet's start the region's mower sets off."""
        if self.schedule is None:
            return 0.0
        return self.schedule.delays_s[self.regions.index(region)]

    @property
    def makespan_s(self) -> float:
        """The slowest region's planned time, or the forecast last finish with the start delays."""
        planned = max(r.est_duration_s for r in self.regions)
        if self.schedule is None:
            return planned
        return max(
            planned,
            max(d + r.est_duration_s for d, r in zip(self.schedule.delays_s, self.regions, strict=True)),
        )

    def for_member(self, index: int) -> Region:
        return next(r for r in self.regions if r.member == index)


def long_axis_bearing(geom: BaseGeometry) -> float:
    """Compass bearing (degrees in [0, 180)) of the long side of the field's minimum rotated rectangle."""
    rectangle = geom.minimum_rotated_rectangle
    assert isinstance(rectangle, Polygon)  # a field has an area, so its rectangle is one
    ring = np.asarray(rectangle.exterior.coords)
    edges = np.diff(ring[:3], axis=0)
    dx, dy = max(edges, key=lambda e: float(np.hypot(*e)))
    return math.degrees(math.atan2(dx, dy)) % 180.0


def _frame(bearing_deg: float) -> tuple[list[float], list[float]]:
    """Affine matrices (shapely order) into and out of the (u, v) frame: v along the cut lines, u across."""
    t = math.radians(bearing_deg)
    d = (math.sin(t), math.cos(t))  # along the cuts
    n = (math.cos(t), -math.sin(t))  # across them
    to_uv = [n[0], n[1], d[0], d[1], 0.0, 0.0]
    from_uv = [n[0], d[0], n[1], d[1], 0.0, 0.0]  # the transpose: a rotation
    return to_uv, from_uv


def body_reach(params: PlanParams) -> float:
    """How much farther than the deck's W/2 the body reaches from the cutter in any heading: the planner
    keeps the cutter that much farther from a region's edge than the deck alone would need."""
    if params.footprint is None:
        return 0.0
    pts = np.asarray(params.footprint, dtype=float)
    rho = float(np.hypot(pts[:, 0] - params.reference_offset_m, pts[:, 1]).max())
    return max(0.0, rho - params.cut_width_m / 2)


def _polygonal(geom: BaseGeometry) -> Polygon | MultiPolygon:
    """The polygons of ``geom`` without slivers (an intersection may leave lines and points too)."""
    geom = shapely.make_valid(geom)
    parts = [g for g in getattr(geom, "geoms", [geom]) if isinstance(g, Polygon | MultiPolygon)]
    polys = [p for g in parts for p in getattr(g, "geoms", [g]) if p.area >= MIN_PIECE_M2]
    if not polys:
        return Polygon()
    return polys[0] if len(polys) == 1 else MultiPolygon(polys)


class _Slabs:
    """The field in the (u, v) frame and slabs of it between cut positions."""

    def __init__(self, geom: BaseGeometry, bearing_deg: float) -> None:
        self.to_uv, self.from_uv = _frame(bearing_deg)
        self.uv = affinity.affine_transform(geom, self.to_uv)
        self.u0, self.v0, self.u1, self.v1 = self.uv.bounds
        self.area = self.uv.area

    def below(self, c: float) -> float:
        return float(self.uv.intersection(box(self.u0 - 1, self.v0 - 1, c, self.v1 + 1)).area)

    def cut_at(self, share: float) -> float:
        """The cut position with ``share`` of the field's area below it (bisection)."""
        lo, hi = self.u0, self.u1
        target = share * self.area
        for _ in range(BISECTION_STEPS):
            mid = (lo + hi) / 2
            if self.below(mid) < target:
                lo = mid
            else:
                hi = mid
        return (lo + hi) / 2

    def slab(self, a: float, b: float) -> Polygon | MultiPolygon:
        """The field between u = a and u = b, back in the field's frame."""
        piece = self.uv.intersection(box(a, self.v0 - 1, b, self.v1 + 1))
        return _polygonal(affinity.affine_transform(piece, self.from_uv))


def _cuts(slabs: _Slabs, rates: Sequence[float]) -> list[float]:
    """Cut positions between consecutive slabs so that rate x area is the same for each."""
    inverse = [1.0 / r for r in rates]
    total = sum(inverse)
    shares = np.cumsum(inverse)[:-1] / total
    return [slabs.cut_at(float(s)) for s in shares]


def _order(slabs: _Slabs, members: Sequence[Member]) -> list[int]:
    """Which member takes each slab, first to last across the field: by position when known."""
    n = len(members)
    known = [m.position for m in members if m.position is not None]
    if len(known) < n or n > MAX_PERMUTED:
        return list(range(n))
    # even slabs as the yardstick: the order only needs to be about right
    cuts = [slabs.cut_at(k / n) for k in range(1, n)]
    bounds = [slabs.u0 - 1, *cuts, slabs.u1 + 1]
    pieces = [slabs.slab(bounds[k], bounds[k + 1]) for k in range(n)]
    positions = [Point(m.position) for m in members if m.position is not None]

    def cost(order: Iterable[int]) -> float:
        return sum(pieces[k].distance(positions[i]) for k, i in enumerate(order))

    return list(min(itertools.permutations(range(n)), key=cost))


def _plan_regions(
    slabs: _Slabs,
    members: Sequence[Member],
    order: Sequence[int],
    rates: Sequence[float],
    margin_m: float,
    planner: Planner,
) -> list[Region]:
    """Each member's slab, overlapping its neighbours', planned for it, without edge passes (a body wider
    than its deck, :mod:`.edges`): the passes, appended at a plan's end and each driven along a whole edge,
    end it beside the obstacles and the seam, where a neighbour's plan also mows or stands once done, and
    no start delay then keeps the two mowers apart; they also mow little for the time they take, so a
    mower paused half way would leave far less than half of its region to hand over."""
    cuts = _cuts(slabs, rates)
    lo = [slabs.u0 - 1, *cuts]
    hi = [*cuts, slabs.u1 + 1]
    regions = []
    for k, i in enumerate(order):
        params = members[i].params
        reach = margin_m / 2 + body_reach(params)
        core = slabs.slab(lo[k], hi[k])
        a = lo[k] - (reach if k > 0 else 0.0)
        b = hi[k] + (reach if k < len(order) - 1 else 0.0)
        region = slabs.slab(a, b)
        if region.is_empty:
            raise PlanningError(f"the field leaves no region for mower {i + 1} of {len(order)}")
        try:
            plan = planner(region, params, region)  # no edge passes yet: see above
        except PlanningError as exc:
            raise PlanningError(f"region {k + 1} of {len(order)} (mower {i + 1}): {exc}") from exc
        regions.append(Region(member=i, core=core, region=region, plan=plan))
    return regions


def union_missed_fraction(geom: BaseGeometry, plans: Sequence[tuple[Plan, float]]) -> float:
    """The share of ``geom`` that none of the plans (each with its cutting width) cuts."""
    if geom.area <= 0:
        return 0.0
    cut = shapely.union_all([swept(p.segments, w) for p, w in plans])
    return max(0.0, 1.0 - float(cut.intersection(geom).area) / geom.area)


def split_field(
    geom: BaseGeometry,
    members: Sequence[Member],
    margin_m: float = DEFAULT_MARGIN_M,
    cut_bearing_deg: float | None = None,
    rounds: int = 1,
    planner: Planner = plan_field,
    safety_distance_m: float = DEFAULT_SAFETY_DISTANCE_M,
) -> FleetSplit:
    """Regions of ``geom`` (local metres, holes are exclusion zones), one per member, each planned for
    its member, balanced by planned time; ``rounds`` more splits after the first, each with the rates the
    previous one measured. ``cut_bearing_deg`` fixes the cut lines' bearing (default: the long axis).
    The regions are then scheduled (:func:`.fleet_schedule.schedule`): each one's direction and start delay
    so that no two mowers come within ``safety_distance_m`` of each other."""
    field_geom = check_field(geom)
    n = len(members)
    if not 1 <= n <= MAX_MOWERS:
        raise PlanningError(f"a fleet plan takes 1 to {MAX_MOWERS} mowers, got {n}")
    if not (isinstance(margin_m, int | float) and math.isfinite(margin_m) and 0 <= margin_m <= 50):
        raise PlanningError(f"overlap margin must be between 0 and 50 m, got {margin_m!r}")
    if isinstance(rounds, bool) or not isinstance(rounds, int) or not 0 <= rounds <= 5:
        raise PlanningError(f"rounds must be an integer from 0 to 5, got {rounds!r}")
    if not (
        isinstance(safety_distance_m, int | float)
        and math.isfinite(safety_distance_m)
        and 0 <= safety_distance_m <= 100
    ):
        raise PlanningError(f"safety distance must be between 0 and 100 m, got {safety_distance_m!r}")
    if cut_bearing_deg is not None and not (
        isinstance(cut_bearing_deg, int | float) and math.isfinite(cut_bearing_deg)
    ):
        raise PlanningError(f"cut bearing must be a finite number of degrees, got {cut_bearing_deg!r}")
    bearing = long_axis_bearing(field_geom) if cut_bearing_deg is None else float(cut_bearing_deg) % 180.0
    slabs = _Slabs(field_geom, bearing)
    order = _order(slabs, members)
    rates = [1.0 / (members[i].params.cut_width_m * members[i].params.speed_mps) for i in order]
    best: list[Region] | None = None
    makespans: list[float] = []
    for _ in range(rounds + 1 if n > 1 else 1):
        regions = _plan_regions(slabs, members, order, rates, margin_m, planner)
        makespan = max(r.est_duration_s for r in regions)
        makespans.append(makespan)
        if best is None or makespan < max(r.est_duration_s for r in best):
            best = regions
        # each mower's rate on the region it had: what the next split balances with
        rates = [max(r.est_duration_s, 1e-6) / max(r.core.area, 1e-6) for r in regions]
    assert best is not None
    missed = union_missed_fraction(field_geom, [(r.plan, members[r.member].params.cut_width_m) for r in best])
    split = FleetSplit(
        regions=best,
        cut_bearing_deg=bearing,
        margin_m=float(margin_m),
        field_area_m2=float(field_geom.area),
        predicted_missed_fraction=missed,
        rounds=makespans,
    )
    if n > 1:
        drivers = [
            Driver(members[r.member].params, r.plan, r.region, members[r.member].position) for r in best
        ]
        split.schedule = schedule(drivers, float(safety_distance_m))
        for region, plan in zip(best, split.schedule.plans, strict=True):
            region.plan = plan  # driven the way the schedule chose
    return split
