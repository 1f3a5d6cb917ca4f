"""When and which way each mower of a fleet plan drives its region, so that two never meet.

Neighbouring regions overlap (:mod:`.fleet_split`), so two mowers that mow their shared margin at the
same time would touch. Each mower's motion is forecast on the plan's own clock (:func:`timeline`: every
segment at its kind's speed, the whole stretched to the plan's ``est_duration_s``, which is the follower's
speed profile of :mod:`.timing`): it stands where it is until its start delay has passed, drives straight
to its region's start at its speed (the transit), then drives its plan, and stands at the plan's end once
done. The distance between two mowers is taken between their body outlines (the footprint, else the
deck), pose by pose on a common clock (:func:`closest_approach`).

:func:`schedule` keeps the mowers apart by, in this order,

1. **direction**: each region is driven as planned or the whole way backwards (the same path, every
   segment reversed, so the mower starts at the other end and works the other way); a reversed plan is
   taken only if its body stays in the region as well as the planned one does. Every combination of
   directions is tried (up to :data:`MAX_DIRECTION_MOWERS` mowers) and the one that keeps the mowers
   farthest apart, and of those the one that needs the least delay, wins;
2. **start delay**: if still too close, mowers are given a delay one by one, longest region first (it
   sets the makespan and starts at once): the smallest delay, on a grid of :data:`DELAY_STEP_S`, after
   which it stays at least the safety distance from every mower placed before it.

What cannot be fixed (a mower that stands in another's region, say) is reported: the forecast closest
approach is in the answer, and it may be below the safety distance.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from backend.planning.footprint import sweep
from backend.planning.types import Plan, PlanParams, Segment

DEFAULT_SAFETY_DISTANCE_M = 5.0
STEP_S = 1.0  # s between forecast poses
DELAY_STEP_S = 5.0  # s between the start delays tried
#: all 2^N combinations of directions are tried up to this many mowers; beyond, the planned ones
MAX_DIRECTION_MOWERS = 4


@dataclass(frozen=True)
class Driver:
    """One mower of the schedule: its vehicle, its region's plan, the region (to check a reversed plan
    against) and where it stands now (local metres; None: already at its plan's start)."""

    params: PlanParams
    plan: Plan
    region: BaseGeometry | None = None
    position: tuple[float, float] | None = None


@dataclass
class Motion:
    """A mower's forecast poses, one every ``STEP_S`` from the fleet's start (index 0)."""

    params: PlanParams
    xy: np.ndarray  # cutter positions
    heading: np.ndarray  # body heading, radians, x east
    reach: float  # the largest distance from the cutter to the body's outline
    begin: int = 0  # the first pose at which the mower is on the field


@dataclass
class Schedule:
    """Per driver (in the order given): its plan (reversed or not), whether reversed, its start delay."""

    plans: list[Plan]
    reversed: list[bool]
    delays_s: list[float]
    closest_approach_m: float | None  # None for one mower
    safety_distance_m: float
    finish_s: list[float] = field(default_factory=list)  # each mower's forecast end from the fleet's start

    @property
    def makespan_s(self) -> float:
        return max(self.finish_s, default=0.0)

    @property
    def safe(self) -> bool:
        return self.closest_approach_m is None or self.closest_approach_m >= self.safety_distance_m


def timeline(plan: Plan, params: PlanParams, step_s: float = STEP_S) -> tuple[np.ndarray, np.ndarray]:
    """Where the cutter is and which way the body faces (radians, x east) every ``step_s`` of the plan:
    each segment at its kind's speed (turns at the turn speed, reversing at the reverse speed), the whole
    stretched to the plan's ``est_duration_s``, which counts the stops and the slowing down."""
    pts, times, heads = [], [], []
    t = 0.0
    for seg in plan.segments:
        c = seg.coords
        if len(c) < 2:
            continue
        d = np.diff(c, axis=0)
        lengths = np.hypot(d[:, 0], d[:, 1])
        keep = lengths > 1e-9
        if not keep.any():
            continue
        reverse = seg.direction == "reverse"
        speed = (
            params.reverse_speed_mps
            if reverse
            else params.turn_speed_mps
            if seg.kind == "turn"
            else params.speed_mps
        )
        heading = np.arctan2(d[keep, 1], d[keep, 0]) + (math.pi if reverse else 0.0)
        seg_t = t + np.concatenate([[0.0], np.cumsum(lengths[keep])]) / speed
        pts.append(np.vstack([c[:1], c[1:][keep]]))
        times.append(seg_t)
        heads.append(np.concatenate([heading[:1], heading]))
        t = float(seg_t[-1])
    if not pts:
        return np.zeros((1, 2)), np.zeros(1)
    xy, tt, hh = np.vstack(pts), np.concatenate(times), np.concatenate(heads)
    total = float(plan.stats.get("est_duration_s") or t) or 1.0
    tt = tt * (total / max(t, 1e-9))
    tt, first = np.unique(tt, return_index=True)
    xy, hh = xy[first], hh[first]
    at = np.arange(0.0, total + step_s, step_s)
    x, y = np.interp(at, tt, xy[:, 0]), np.interp(at, tt, xy[:, 1])
    h = np.interp(at, tt, np.unwrap(hh))
    return np.column_stack([x, y]), h


def outline_reach(params: PlanParams) -> float:
    """The largest distance from the cutter to a corner of the body's outline (the deck's without one)."""
    pts = _outline(params)
    return float(np.hypot(pts[:, 0] - params.reference_offset_m, pts[:, 1]).max())


def _outline(params: PlanParams) -> np.ndarray:
    if params.footprint is not None:
        return np.asarray(params.footprint, dtype=float)
    d, h = params.reference_offset_m, params.cut_width_m / 2  # the deck alone
    return np.array([(d - 0.1, -h), (d + 0.1, -h), (d + 0.1, h), (d - 0.1, h)])


def bodies(params: PlanParams, xy: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Body outlines (shapely polygons) at the cutter positions ``xy`` facing ``heading``."""
    outline = _outline(params)
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    rear_x = xy[:, :1] - params.reference_offset_m * c
    rear_y = xy[:, 1:] - params.reference_offset_m * s
    wx = rear_x + outline[None, :, 0] * c - outline[None, :, 1] * s
    wy = rear_y + outline[None, :, 0] * s + outline[None, :, 1] * c
    return np.asarray(shapely.polygons(np.stack([wx, wy], axis=-1)))


def motion(
    plan: Plan,
    params: PlanParams,
    position: tuple[float, float] | None = None,
    delay_s: float = 0.0,
    step_s: float = STEP_S,
    route: tuple[np.ndarray, np.ndarray] | None = None,
) -> Motion:
    """The mower's poses: standing at ``position`` for ``delay_s``, the straight transit from there to
    the plan's start at its speed, then the plan (``route``, else :func:`timeline`). Without a known
    position the mower is not on the field before its start (it is brought to its start when its
    mission is dispatched)."""
    xy, h = route if route is not None else timeline(plan, params, step_s)
    start = xy[0]
    at = np.asarray(position if position is not None else start, dtype=float)
    wait = max(0, round(delay_s / step_s))
    gap = float(np.hypot(*(start - at)))
    drive = math.ceil(gap / params.speed_mps / step_s) if gap > 0.5 else 0
    bearing = math.atan2(start[1] - at[1], start[0] - at[0]) if drive else float(h[0])
    frac = np.arange(drive)[:, None] / max(drive, 1)
    transit = at[None, :] + frac * (start - at)[None, :]
    xs = np.vstack([np.repeat(at[None, :], wait, axis=0), transit, xy])
    hs = np.concatenate([np.full(wait, bearing), np.full(drive, bearing), h])
    return Motion(params, xs, hs, outline_reach(params), 0 if position is not None else wait)


def _aligned(a: Motion, b: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Indices into ``a`` and ``b`` of the steps both are on the field (each standing at its last pose
    once done)."""
    n = max(len(a.xy), len(b.xy))
    steps = np.arange(max(a.begin, b.begin), n)
    return np.minimum(steps, len(a.xy) - 1), np.minimum(steps, len(b.xy) - 1)


def lower_bound(a: Motion, b: Motion) -> float:
    """A distance the outlines of ``a`` and ``b`` never come under: centre distance minus both reaches."""
    ia, ib = _aligned(a, b)
    if not len(ia):
        return math.inf
    return float(np.hypot(*(a.xy[ia] - b.xy[ib]).T).min()) - a.reach - b.reach


def pair_distance(a: Motion, b: Motion, below: float = math.inf) -> float:
    """The smallest distance between the body outlines of ``a`` and ``b`` over time; only poses whose
    lower bound (centre distance minus both reaches) is under ``below`` and near the pair's smallest are
    measured exactly, the others cannot be the minimum."""
    ia, ib = _aligned(a, b)
    if not len(ia):
        return math.inf
    centre = np.hypot(*(a.xy[ia] - b.xy[ib]).T)
    lower = centre - a.reach - b.reach  # the outlines are at least this far apart
    near = lower < min(below, float(lower.min()) + a.reach + b.reach)
    if not near.any():
        return float(lower.min())
    pa = bodies(a.params, a.xy[ia][near], a.heading[ia][near])
    pb = bodies(b.params, b.xy[ib][near], b.heading[ib][near])
    return float(shapely.distance(pa, pb).min())


def closest_approach(motions: Sequence[Motion]) -> float:
    """The smallest distance between any two mowers' body outlines (``inf`` for one)."""
    best = math.inf
    for a, b in itertools.combinations(motions, 2):
        best = min(best, pair_distance(a, b, best))
    return best


def reversed_plan(plan: Plan) -> Plan:
    """The same path driven from its end to its start: segments in the opposite order, each one's points
    reversed, its direction kept (a forward leg is still driven forwards, the other way along it)."""
    n = len(plan.segments)
    segments = [
        Segment(coords=s.coords[::-1].copy(), kind=s.kind, direction=s.direction, cutting=s.cutting)
        for s in reversed(plan.segments)
    ]
    return Plan(
        segments=segments, stats=dict(plan.stats), exempt=[n - 1 - i for i in plan.exempt], uncut=plan.uncut
    )


def _both_ways(driver: Driver) -> list[Plan]:
    """The plan, and its reverse when the body stays in the region as well on it (or no region is given
    to check against: then the planned way only)."""
    if driver.region is None:
        return [driver.plan]
    back = reversed_plan(driver.plan)
    exempt = set(driver.plan.exempt)
    planned = sweep(driver.plan.segments, driver.region, driver.params, exempt).violations
    if sweep(back.segments, driver.region, driver.params, set(back.exempt)).violations > planned:
        return [driver.plan]
    return [driver.plan, back]


def _delays(
    drivers: Sequence[Driver],
    plans: Sequence[Plan],
    routes: Sequence[tuple[np.ndarray, np.ndarray]],
    safety_m: float,
    step_s: float,
) -> tuple[list[float], list[Motion]]:
    """Start delays that keep each mower ``safety_m`` from the others, longest region first at once.
    The search asks the cheap lower bound (:func:`lower_bound`), so a delay found is safe for certain
    and at most a few seconds longer than the least that would be."""
    n = len(drivers)
    order = sorted(range(n), key=lambda i: -float(plans[i].stats.get("est_duration_s", 0.0)))
    delays = [0.0] * n
    placed: dict[int, Motion] = {}
    for i in order:
        d = drivers[i]

        def at(delay: float, i: int = i, d: Driver = d) -> Motion:
            return motion(plans[i], d.params, d.position, delay, step_s, routes[i])

        if not placed:
            placed[i] = at(0.0)
            continue
        horizon = max(len(m.xy) for m in placed.values()) * step_s
        best_gap, best_delay = -math.inf, 0.0
        delay = 0.0
        while delay <= horizon + DELAY_STEP_S:
            gap = min(lower_bound(at(delay), other) for other in placed.values())
            if gap >= safety_m:
                best_delay = delay
                break
            if gap > best_gap + 1e-6:
                best_gap, best_delay = gap, delay
            delay += DELAY_STEP_S
        delays[i] = best_delay
        placed[i] = at(best_delay)
    return delays, [placed[i] for i in range(n)]


def schedule(
    drivers: Sequence[Driver], safety_distance_m: float = DEFAULT_SAFETY_DISTANCE_M, step_s: float = STEP_S
) -> Schedule:
    """Each driver's direction and start delay so that no two come within ``safety_distance_m`` of each
    other (body outlines), and the forecast closest approach that results."""
    if not (math.isfinite(safety_distance_m) and safety_distance_m >= 0):
        raise ValueError(f"safety distance must be a finite number of metres >= 0, got {safety_distance_m!r}")
    n = len(drivers)
    if n == 1:
        d = drivers[0]
        m = motion(d.plan, d.params, d.position, 0.0, step_s)
        return Schedule([d.plan], [False], [0.0], None, safety_distance_m, [len(m.xy) * step_s])
    ways = [_both_ways(d) for d in drivers] if n <= MAX_DIRECTION_MOWERS else [[d.plan] for d in drivers]
    best: tuple[tuple[bool, float, float], Schedule] | None = None
    timelines = [[timeline(p, d.params, step_s) for p in w] for w, d in zip(ways, drivers, strict=True)]
    for choice in itertools.product(*(range(len(w)) for w in ways)):
        plans = [ways[i][c] for i, c in enumerate(choice)]
        routes = [timelines[i][c] for i, c in enumerate(choice)]
        motions = [
            motion(p, d.params, d.position, 0.0, step_s, r)
            for p, d, r in zip(plans, drivers, routes, strict=True)
        ]
        gap = closest_approach(motions)
        delays = [0.0] * n
        if gap < safety_distance_m:
            delays, motions = _delays(drivers, plans, routes, safety_distance_m, step_s)
            gap = closest_approach(motions)
        finish = [len(m.xy) * step_s for m in motions]
        # safe first, then the shortest makespan, then the widest gap
        safe = gap >= safety_distance_m
        key = (safe, -max(finish) if safe else gap, gap)
        if best is None or key > best[0]:
            best = key, Schedule(plans, [c == 1 for c in choice], delays, gap, safety_distance_m, finish)
    assert best is not None
    return best[1]
