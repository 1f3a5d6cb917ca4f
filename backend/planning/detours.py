"""Detours from the last headland pass: corners mowed on the way round instead of after the end.

The outermost headland pass is driven last, all the way round the field, so it passes every corner the
turning circle rounds off. A piece of grass of at least :data:`cleanup.MUST_MOW_M2` near it is mowed
from there: the mower leaves the pass on a straight stretch before the piece, drives its cleanup pass into
the corner (as the cleanup stage would), backs out onto the pass a little behind where it left it, and
drives on. That costs the way in and out and the few metres driven twice, where the cleanup stage would
drive to the corner from wherever the path ended (a hundred metres and more on the paper's field).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry
from shapely.ops import substring

from backend.planning.cleanup import MUST_MOW_M2, _Cleaner, _pieces
from backend.planning.geometry import polyline_length
from backend.planning.route import Start, Way, ring_pose, straight_stations
from backend.planning.turns import Pose
from backend.planning.types import Segment
from protocol.plan_format import Direction

#: how far before a piece (along the pass) the mower may leave it, and how far behind that it may rejoin
LEAVE_BEFORE_M = 25.0
REJOIN_BEHIND_M = 12.0
#: a detour longer than this (m, driving included) is left to the cleanup stage
MAX_DETOUR_M = 90.0
STATION_STEP_M = 2.0
#: passes a detour may drive after its first, over what the first left of its piece
MORE_PASSES = 2
#: pieces farther than this many turning radii from the pass get no detour
NEAR_R = 2.0
#: pieces closer together than this are mowed on one detour (m)
GROUP_M = 6.0
#: one pass of a detour: (way in, the pass, the direction it is driven in)
DetourPass = tuple[Way, NDArray[np.float64], Direction]
#: (leave station, rejoin station, passes, way back)
Detour = tuple[float, float, list[DetourPass], Way]


def with_detours(
    segments: list[Segment], cleaner: _Cleaner, left: BaseGeometry
) -> tuple[list[Segment], BaseGeometry, list[int]]:
    """``segments`` with detours spliced into the final headland pass (planned by ``cleaner``, the
    cleanup stage for the field), what is still uncut, and the
    indices of the detours' segments (ways in and out, passes) in the new list. The plan is returned
    unchanged when it does not end with a closed headland loop."""
    ring = _closing_loop(segments)
    if ring is None:
        return segments, left, []
    pieces = [p for p in _pieces(left) if p.area >= MUST_MOW_M2]
    if not pieces:
        return segments, left, []
    line = LineString(ring)
    total = line.length
    chosen = _non_overlapping(_detours_over(cleaner, ring, line, total, pieces))
    if not chosen:
        return segments, left, []
    out, mowed, on_detour = _spliced(segments[:-1], chosen, line, total, cleaner.w)
    return out, left.difference(shapely.union_all(mowed)), on_detour


def _closing_loop(segments: list[Segment]) -> np.ndarray | None:
    """The coordinates of the closed headland loop that ends ``segments``, or None if they end otherwise."""
    if not segments or segments[-1].kind != "headland":
        return None
    ring = segments[-1].coords
    if len(ring) < 4 or float(np.hypot(*(ring[-1] - ring[0]))) > 1e-6:
        return None
    return ring


def _detours_over(
    cleaner: _Cleaner, ring: np.ndarray, line: LineString, total: float, pieces: Sequence[BaseGeometry]
) -> list[Detour]:
    """The detours found over the pieces near the pass, pieces close together on one detour."""
    found = []
    done: set[int] = set()
    for i, piece in enumerate(pieces):
        if i in done or float(line.distance(piece)) > NEAR_R * cleaner.r:
            continue  # (a piece far from the pass is left to the cleanup stage)
        # pieces close together (the two sides of a corner) are mowed on one detour
        group = [j for j, q in enumerate(pieces) if j not in done and q.distance(piece) < GROUP_M]
        done.update(group)
        detour = _detour(cleaner, ring, line, total, shapely.union_all([pieces[j] for j in group]))
        if detour is not None:
            found.append(detour)
    return found


def _non_overlapping(found: list[Detour]) -> list[Detour]:
    """Detours that do not overlap, in the order the pass meets them: each rejoins after the previous
    one left."""
    found.sort(key=lambda d: d[0])
    chosen, last_leave = [], 0.0
    for d in found:
        if d[1] > last_leave + 1e-6:  # rejoins after the previous detour left (and after the start)
            chosen.append(d)
            last_leave = d[0]
    return chosen


def _spliced(
    before: list[Segment], chosen: list[Detour], line: LineString, total: float, cut_width: float
) -> tuple[list[Segment], list[BaseGeometry], list[int]]:
    """``before`` followed by the final pass along ``line`` with the ``chosen`` detours spliced in: the
    segments, the ground the detours' passes mow and the indices of the detours' segments."""
    out = list(before)
    on_detour: list[int] = []
    at = 0.0
    mowed: list[BaseGeometry] = []

    def add(seg: Segment, detour: bool) -> None:
        if len(seg.coords) >= 2:
            if detour:
                on_detour.append(len(out))
            out.append(seg)

    for leave, rejoin, passes, pieces_out in chosen:
        add(Segment(_along(line, at, leave), "headland"), False)
        for pieces_in, pass_line, direction in passes:
            for pts, dirn in pieces_in:
                add(Segment(pts, "transit", dirn, cutting=False), True)
            add(Segment(pass_line, "swath", direction, cutting=True), True)
            mowed.append(LineString(pass_line).buffer(cut_width / 2, cap_style="flat"))
        for pts, dirn in pieces_out:
            add(Segment(pts, "transit", dirn, cutting=False), True)
        at = rejoin
    add(Segment(_along(line, at, total), "headland"), False)
    return out, mowed, on_detour


def _along(line: LineString, a: float, b: float) -> np.ndarray:
    return np.asarray(substring(line, a, b).coords)


def _detour(
    cleaner: _Cleaner, ring: np.ndarray, line: LineString, total: float, piece: BaseGeometry
) -> Detour | None:
    """(leave station, rejoin station, way in, pass, its direction, way back) for the cheapest detour
    over ``piece`` within :data:`MAX_DETOUR_M`, or None."""
    first = max(_pieces(piece), key=lambda g: g.area, default=None)
    if first is None:
        return None
    target = first.intersection(cleaner.reach)
    if target.area < MUST_MOW_M2 / 2:
        return None
    cands = cleaner.candidates(target)
    if not cands:
        return None
    p0, p1, _, room0, room1 = cands[0]
    near = float(line.project(shapely.Point(*target.representative_point().coords[0])))
    ahead = straight_stations(ring, near - LEAVE_BEFORE_M, LEAVE_BEFORE_M, STATION_STEP_M)
    leaves = [s for s in ahead if s <= near]
    best: tuple[float, Detour] | None = None
    for leave in leaves[::-1]:  # the latest first: the fewest metres driven twice
        pose = ring_pose(ring, leave)[0]
        cleaner.checks = 0
        for a, b, room in ((p0, p1, room0), (p1, p0, room1)):
            costed = _detour_from(cleaner, ring, piece, leave, pose, (a, b, room))
            if costed is not None and costed[0] <= MAX_DETOUR_M and (best is None or costed[0] < best[0]):
                best = costed
        if best is not None:
            break
    return None if best is None else best[1]


def _detour_from(
    cleaner: _Cleaner,
    ring: np.ndarray,
    piece: BaseGeometry,
    leave: float,
    pose: Pose,
    first: tuple[NDArray[np.float64], NDArray[np.float64], float],
) -> tuple[float, Detour] | None:
    """The detour that leaves the pass at station ``leave`` (``pose``) onto the ``first`` pass (from a to
    b, with its room), drives up to :data:`MORE_PASSES` more over what is left of ``piece`` and rejoins
    the pass: (metres it costs, the detour), or None where there is no way in or back."""
    a, b, room = first
    way = cleaner._direct([([], pose)], a, b, room)
    if way is None:
        return None
    pieces_in, lead, direction = way
    pass_line = np.vstack([lead, b])
    if float(np.hypot(*(b - lead))) < 1e-6:
        return None
    h = math.atan2(b[1] - lead[1], b[0] - lead[0]) + (math.pi if direction == "reverse" else 0.0)
    end = Pose(float(b[0]), float(b[1]), h)
    passes: list[DetourPass] = [(pieces_in, pass_line, direction)]
    rest = piece.difference(LineString(pass_line).buffer(cleaner.w / 2, cap_style="flat"))
    for _ in range(MORE_PASSES):
        more = _next_pass(cleaner, rest, end)
        if more is None:
            break
        passes.append(more[0])
        end, rest = more[1], rest.difference(more[2])
    back = _way_back(cleaner, ring, leave, end)
    if back is None:
        return None
    rejoin, pieces_out = back
    cost = (
        sum(polyline_length(p) for w, line, _ in passes for p, _ in [*w, (line, "")])
        + sum(polyline_length(p) for p, _ in pieces_out)
        + (leave - rejoin)
    )
    return cost, (leave, rejoin, passes, pieces_out)


def _next_pass(
    cleaner: _Cleaner, rest: BaseGeometry, pose: Pose
) -> tuple[DetourPass, Pose, BaseGeometry] | None:
    """From ``pose`` (the end of a detour's pass), the next pass over what is left of its piece, if that
    is at least half of :data:`cleanup.MUST_MOW_M2`: ((way in, pass, direction), end pose, ground mowed)."""
    left = [p for p in _pieces(rest) if p.area >= MUST_MOW_M2 / 2]
    if not left:
        return None
    target = left[0].intersection(cleaner.reach)
    cands = cleaner.candidates(target)
    if not cands:
        return None
    p0, p1, _, room0, room1 = cands[0]
    cleaner.checks = 0
    starts: list[Start] = [([], pose), *cleaner._backed_out(pose)]
    for a, b, room in ((p0, p1, room0), (p1, p0, room1)):
        way = cleaner._direct(starts, a, b, room)
        if way is None or float(np.hypot(*(b - way[1]))) < 1e-6:
            continue
        pieces_in, lead, direction = way
        h = math.atan2(b[1] - lead[1], b[0] - lead[0]) + (math.pi if direction == "reverse" else 0.0)
        line = np.vstack([lead, b])
        return (
            (pieces_in, line, direction),
            Pose(float(b[0]), float(b[1]), h),
            LineString(line).buffer(cleaner.w / 2, cap_style="flat"),
        )
    return None


def _way_back(cleaner: _Cleaner, ring: np.ndarray, leave: float, end: Pose) -> tuple[float, Way] | None:
    """A Dubins path from ``end`` onto the pass at a straight station at most :data:`REJOIN_BEHIND_M`
    behind ``leave`` (the nearest behind first): (station, pieces)."""
    stations = straight_stations(ring, leave - REJOIN_BEHIND_M, REJOIN_BEHIND_M, STATION_STEP_M)
    for s in stations[::-1]:
        if s > leave:
            continue  # round past the loop's start: the loop would be cut in two
        cleaner.checks = 0
        m = cleaner._dubins(end, ring_pose(ring, s)[0])
        if m is not None:
            return s, list(m.pieces)
    return None
