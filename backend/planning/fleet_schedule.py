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
2. **start delay**: mowers are given a delay one by one, longest region first (it sets the makespan
   and starts at once): the smallest delay, a multiple of :data:`DELAY_STEP_S`, with which it stays at
   least the safety distance from every mower placed before it **even if they are off their forecast**:
   all slower or faster alike by :data:`PACE_ERROR`, and each off the other by :data:`TIMING_SLACK_S`
   plus :data:`RELATIVE_DRIFT` of the time since the start (real mowers keep their own pace, and are
   dispatched one after another). Every pair of poses closer than the safety
   distance in space forbids the delays that would bring the two there within that tolerance of each
   other (an interval of delays; one mower standing at its end, or waiting where it stands, forbids
   all delays from or up to one value), and the smallest delay outside them all is taken.

Where no delay does with the tolerance, delays that do at the forecast pace are taken. What cannot be
fixed at all (two mowers whose plans end next to each other, where they stand once done) is reported:
the forecast closest approach is in the answer, and it may be below the safety distance.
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
DELAY_STEP_S = 5.0  # s: start delays are multiples of this
#: the mowers may all drive this much slower (first) or faster than forecast (simulated missions took
#: 5-10 % longer on a loaded machine): what one does some time after another is off by that share
PACE_ERROR = (-0.05, 0.15)
#: and each may be off the other by this much (dispatched one after another) ...
TIMING_SLACK_S = 10.0
#: ... plus this share of the time since the fleet's start
RELATIVE_DRIFT = 0.03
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


def _span(offset: np.ndarray, at: np.ndarray, tolerant: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The start delays (s) that bring two mowers to one place together, when the placed one gets there
    ``offset`` plan seconds after the other's route does, ``at`` plan seconds after the start. Both may
    run slower or faster than forecast alike (:data:`PACE_ERROR`: the offset scales with it), and each
    may be off the other by :data:`TIMING_SLACK_S` plus :data:`RELATIVE_DRIFT` of the time; none of it
    when not ``tolerant`` (the forecast taken as it is)."""
    offset, at = np.asarray(offset, dtype=float), np.asarray(at, dtype=float)
    if not tolerant:
        return offset, offset
    lo_pace, hi_pace = (1.0 + PACE_ERROR[0]) * offset, (1.0 + PACE_ERROR[1]) * offset
    slack = TIMING_SLACK_S + RELATIVE_DRIFT * at
    return np.minimum(lo_pace, hi_pace) - slack, np.maximum(lo_pace, hi_pace) + slack


def _close(
    a_xy: np.ndarray,
    a_head: np.ndarray,
    pa: PlanParams,
    b_xy: np.ndarray,
    b_head: np.ndarray,
    pb: PlanParams,
    safety_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (into ``a_xy``, ``b_xy``) of poses whose body outlines are closer than ``safety_m``."""
    if not len(a_xy) or not len(b_xy):
        return np.zeros(0, int), np.zeros(0, int)
    reach = outline_reach(pa) + outline_reach(pb)
    tree = shapely.STRtree(np.asarray(shapely.points(b_xy)))
    ia, ib = tree.query(shapely.points(a_xy), predicate="dwithin", distance=safety_m + reach)
    if not len(ia):
        return ia, ib
    gap = shapely.distance(bodies(pa, a_xy[ia], a_head[ia]), bodies(pb, b_xy[ib], b_head[ib]))
    keep = gap < safety_m
    return ia[keep], ib[keep]


def _forbidden(
    placed: Motion, route: Motion, safety_m: float, tolerant: bool = True
) -> tuple[list[tuple[float, float]], bool]:
    """The start delays (s) of ``route`` (its motion without delay: transit and plan) that would bring it
    closer than ``safety_m`` to ``placed`` at some time, allowing each a timing error of
    :func:`_span`: closed intervals, and whether every delay does (their ends meet)."""
    la, lb = len(placed.xy), len(route.xy)
    a_xy, a_h = placed.xy[placed.begin :], placed.heading[placed.begin :]
    out: list[tuple[float, float]] = []
    # moving past each other: pose i of the placed one and j of the other meet if i ~ d + j
    ia, jb = _close(a_xy, a_h, placed.params, route.xy, route.heading, route.params, safety_m)
    i = (ia + placed.begin).astype(float)
    lo, hi = _span(i - jb, np.maximum(i, jb), tolerant)
    out += list(zip(lo.tolist(), hi.tolist(), strict=True))
    end_a = placed.xy[-1:], placed.heading[-1:]
    end_b = route.xy[-1:], route.heading[-1:]
    # the other drives past where the placed one stands once done: from the delay la - 1 - j on
    _, jb = _close(*end_a, placed.params, route.xy, route.heading, route.params, safety_m)
    if len(jb):
        lo, _ = _span(la - 1 - jb, np.full(len(jb), la), tolerant)
        out.append((float(lo.min()), math.inf))
    # the placed one drives past where the other stands once done: up to the delay i - (lb - 1)
    ia, _ = _close(a_xy, a_h, placed.params, *end_b, route.params, safety_m)
    if len(ia):
        i = (ia + placed.begin).astype(float)
        _, hi = _span(i - (lb - 1), i, tolerant)
        out.append((-math.inf, float(hi.max())))
    both_ends = len(_close(*end_a, placed.params, *end_b, route.params, safety_m)[0]) > 0
    return out, both_ends


def _wait_forbidden(
    placed: Motion, stand: np.ndarray, heading: float, params: PlanParams, safety_m: float, tolerant: bool
) -> list[tuple[float, float]]:
    """Delays during which a mower waiting at ``stand`` would have ``placed`` come too close: from the
    first time it comes by (less the tolerance) on."""
    ia, _ = _close(
        placed.xy[placed.begin :],
        placed.heading[placed.begin :],
        placed.params,
        stand[None, :],
        np.array([heading]),
        params,
        safety_m,
    )
    if not len(ia):
        return []
    i = (ia + placed.begin).astype(float)
    lo, _ = _span(i, i, tolerant)
    return [(float(lo.min()), math.inf)]


def _first_free(intervals: list[tuple[float, float]], step: float) -> float | None:
    """The smallest delay >= 0, on a grid of ``step``, in none of the closed ``intervals``."""
    d = 0.0
    for lo, hi in sorted(intervals):
        if hi < d:
            continue
        if lo > d:
            return d
        if math.isinf(hi):
            return None
        d = math.ceil((hi + 1e-9) / step) * step
    return d


def _delays(
    drivers: Sequence[Driver],
    plans: Sequence[Plan],
    routes: Sequence[tuple[np.ndarray, np.ndarray]],
    safety_m: float,
    step_s: float,
    tolerant: bool = True,
) -> tuple[list[float], list[Motion]] | None:
    """Start delays that keep each mower ``safety_m`` from the others even if each is off its forecast by
    :func:`_span`, longest region first at once; None when no delay can (two mowers end too
    close to each other, say)."""
    n = len(drivers)
    order = sorted(range(n), key=lambda i: -float(plans[i].stats.get("est_duration_s", 0.0)))
    delays = [0.0] * n
    placed: dict[int, Motion] = {}
    for i in order:
        d = drivers[i]
        moving = motion(plans[i], d.params, d.position, 0.0, step_s, routes[i])
        moving.begin = 0
        intervals: list[tuple[float, float]] = []
        for other in placed.values():
            more, stuck = _forbidden(other, moving, safety_m, tolerant)
            if stuck:
                return None
            intervals += [(lo * step_s, hi * step_s) for lo, hi in more]
            if d.position is not None:
                stand = np.asarray(d.position, dtype=float)
                intervals += [
                    (lo * step_s, hi * step_s)
                    for lo, hi in _wait_forbidden(
                        other, stand, float(moving.heading[0]), d.params, safety_m, tolerant
                    )
                ]
        delay = _first_free(intervals, DELAY_STEP_S) if placed else 0.0
        if delay is None:
            return None
        delays[i] = delay
        placed[i] = motion(plans[i], d.params, d.position, delay, step_s, routes[i])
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
        delays = [0.0] * n
        found = _delays(drivers, plans, routes, safety_distance_m, step_s)
        robust = found is not None
        if found is None:  # no delay keeps them apart with the tolerance: at least at the forecast pace
            found = _delays(drivers, plans, routes, safety_distance_m, step_s, tolerant=False)
        if found is not None:
            delays, motions = found
        gap = closest_approach(motions)
        finish = [len(m.xy) * step_s for m in motions]
        # safe first, then the shortest makespan, then the widest gap
        safe = robust and gap >= safety_distance_m
        key = (safe, -max(finish) if safe else gap, gap)
        if best is None or key > best[0]:
            best = key, Schedule(plans, [c == 1 for c in choice], delays, gap, safety_distance_m, finish)
    assert best is not None
    return best[1]
