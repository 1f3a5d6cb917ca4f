"""How far the mower backs up in one go: the limit holds for the whole run of reverse driving.

Each stage keeps its own reverse manoeuvres short (:data:`route.MAX_REVERSE_M`, the cleanup's ways into
corners :data:`cleanup.MAX_REVERSE_IN_M`), but consecutive ones add up: a corner backed out of straight
and then a reverse Dubins path, a retrace back along a whole swath, the last cleanup pass left in reverse.
A run is a stretch of consecutive segments driven in reverse with the cutter off (a swath the round trip
mows in reverse is the pattern, not a manoeuvre). :func:`limit_reverse_runs` plans every run longer than
:data:`MAX_REVERSE_RUN_M` again, together with the transits after it up to the next cut: the same poses
joined by a path whose runs keep to the limit (forward round through a road, or reverse no farther
than the limit allows), inside the region the router checks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from backend.planning.geometry import polyline_length
from backend.planning.route import Router
from backend.planning.turns import Pose
from backend.planning.types import Segment
from protocol.plan_format import Direction

#: the longest run of reverse driving with the cutter off (m): the cleanup's longest way into a corner
MAX_REVERSE_RUN_M = 25.0


def _backing(seg: Segment) -> bool:
    return seg.direction == "reverse" and not seg.cutting and len(seg.coords) > 1


def reverse_runs(segments: Sequence[Segment]) -> list[tuple[int, int, float]]:
    """Every run of consecutive segments backed with the cutter off: (first, last, metres)."""
    runs: list[tuple[int, int, float]] = []
    for i, seg in enumerate(segments):
        if not _backing(seg):
            continue
        if runs and runs[-1][1] == i - 1:
            first, _, metres = runs[-1]
            runs[-1] = (first, i, metres + seg.length)
        else:
            runs.append((i, i, seg.length))
    return runs


def longest_reverse_run(segments: Sequence[Segment]) -> float:
    """Metres of the longest run of reverse driving with the cutter off."""
    return max((m for _, _, m in reverse_runs(segments)), default=0.0)


def _pose(seg: Segment, at_end: bool) -> Pose:
    """The body's pose at the start or end of ``seg`` (facing against the motion when reversing)."""
    c = seg.coords
    d = c[-1] - c[-2] if at_end else c[1] - c[0]
    h = math.atan2(d[1], d[0]) + (math.pi if seg.direction == "reverse" else 0.0)
    p = c[-1] if at_end else c[0]
    return Pose(float(p[0]), float(p[1]), h)


def _within(pieces: Sequence[tuple[np.ndarray, Direction]], after: float, limit: float) -> bool:
    """Whether the reverse runs of ``pieces`` keep to ``limit``, its last one together with the ``after``
    metres still backed after it (the segment before a run is never backed: the run would be longer)."""
    runs: list[float] = []
    previous: Direction | None = None
    for pts, direction in pieces:
        if direction == "reverse":
            length = polyline_length(pts)
            if previous == "reverse":
                runs[-1] += length
            else:
                runs.append(length)
        previous = direction
    if previous == "reverse":
        runs[-1] += after
    else:
        runs.append(after)
    return max(runs) <= limit + 1e-6


def routers_for(
    region: BaseGeometry, cut_width: float, radius: float, roads: list[np.ndarray], limit: float
) -> list[Router]:
    """Routers in ``region`` (the deck's planned region: the cutter kept W/2 inside it): one that may
    back up to ``limit`` in one path, one that drives forward only."""
    centre = region.buffer(-(cut_width / 2 - 5e-4), quad_segs=16)
    shapely.prepare(centre)

    def ok(pts: np.ndarray) -> bool:
        return bool(centre.contains(shapely.linestrings(pts)))

    def inside(pts: np.ndarray) -> bool:
        return bool(shapely.intersects_xy(centre, pts[:, 0], pts[:, 1]).all())

    return [Router(ok, radius, roads, inside=inside, max_reverse=back) for back in (limit, 0.0)]


def limit_reverse_runs(
    segments: list[Segment],
    make_routers: Callable[[], Sequence[Router]],
    limit: float = MAX_REVERSE_RUN_M,
) -> tuple[list[Segment], list[list[int]]]:
    """``segments`` with every reverse run longer than ``limit`` planned again by the first of the
    routers (``make_routers``, called only when a run is too long) that finds a way keeping to it; and
    for each old segment, the new segments it became (an old index to remap: the plan's exempt hops,
    its cleanup and detour sequences)."""
    runs = [r for r in reverse_runs(segments) if r[2] > limit + 1e-6]
    routers = make_routers() if runs else ()
    if not runs or not routers:
        return segments, [[i] for i in range(len(segments))]
    out: list[Segment] = []
    mapping: list[list[int]] = []
    k = 0
    for first, last, _ in runs:
        if first < k:
            continue  # planned again with the run before it
        while k < first:
            mapping.append([len(out)])
            out.append(segments[k])
            k += 1
        span = _replan(segments, first, last, routers, limit)
        if span is None:
            continue  # left as it is: the next segments are copied on
        end, pieces = span
        new = [Segment(p, "transit", d, cutting=False) for p, d in pieces if len(p) > 1]
        ids = list(range(len(out), len(out) + len(new)))
        out.extend(new)
        for _ in range(first, end + 1):
            mapping.append(ids)
        k = end + 1
    while k < len(segments):
        mapping.append([len(out)])
        out.append(segments[k])
        k += 1
    return out, mapping


def _replan(
    segments: list[Segment], first: int, last: int, routers: Sequence[Router], limit: float
) -> tuple[int, list[tuple[np.ndarray, Direction]]] | None:
    """A way from the start of the run ``first..last`` to the end of one of the non-cutting segments
    after it (the farthest first: the transit the run began), keeping reverse runs to ``limit``:
    (last segment replaced, pieces) or None."""
    start = _pose(segments[first], at_end=False)
    end = last
    while end + 1 < len(segments) and not segments[end + 1].cutting and segments[end + 1].kind == "transit":
        end += 1
    for stop in range(end, first - 1, -1):
        if len(segments[stop].coords) < 2:
            continue
        after = 0.0  # the backing that stays after the replaced segments (when ``stop`` is inside the run)
        for seg in segments[stop + 1 :]:
            if not _backing(seg):
                break
            after += seg.length
        goal = _pose(segments[stop], at_end=True)
        for router in routers:
            m = router.connect(start, goal, tries=12)
            if m is not None and _within(m.pieces, after, limit):
                return stop, list(m.pieces)
            road = router.via_road(start, goal)
            if road is not None and _within(road, after, limit):
                return stop, list(road)
    return None


def remap(indices: Sequence[int], mapping: list[list[int]]) -> list[int]:
    """Old segment indices as new ones (a replaced segment: every segment that replaced it)."""
    return sorted({n for i in indices if 0 <= i < len(mapping) for n in mapping[i]})
