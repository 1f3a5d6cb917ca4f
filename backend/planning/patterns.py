"""Coverage patterns for one cell: the paper's round trip and boustrophedon with turns.

Both work in a canonical frame (lines ordered by increasing x', first line driven towards +y'); the other
three starting corners are mirror images, mapped by :class:`Mirror`. ``ok(points)`` tells whether a
polyline keeps the whole cutter footprint inside the field and out of exclusion zones.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from backend.planning.decompose import Swath
from backend.planning.turns import Manoeuvre, Pose, dubins_candidates, k_turn, s_curve, s_curve_length
from protocol.plan_format import Direction, Kind

Checker = Callable[[np.ndarray], bool]
UP, DOWN = math.pi / 2, -math.pi / 2
#: How far a line change may slide along the lines, in steps, looking for room inside the field.
SEARCH_STEPS = 48
#: How much of an S-shift lies beyond the end of the next line's need interval. The grass an S-shift
#: leaves uncut beside the next line is a wedge in the shift's second half; with half the shift in the
#: headland, that wedge falls under the headland passes while the current line runs on only half a
#: shift length (1 would leave nothing to the headland but double-mow a whole shift length per line).
REACH = 0.5


@dataclass
class Piece:
    coords: np.ndarray
    kind: Kind
    direction: Direction
    cutting: bool = True


@dataclass
class PathBuilder:
    pieces: list[Piece] = field(default_factory=list)

    def add(self, coords: np.ndarray, kind: Kind, direction: Direction, cutting: bool = True) -> None:
        coords = np.asarray(coords, dtype=float)
        if len(coords) < 2 or (np.hypot(*(coords[-1] - coords[0])) < 1e-9 and len(coords) == 2):
            return
        last = self.pieces[-1] if self.pieces else None
        if last and (last.kind, last.direction, last.cutting) == (kind, direction, cutting):
            if np.allclose(last.coords[-1], coords[0], atol=1e-9):
                coords = coords[1:]
            last.coords = np.vstack([last.coords, coords])
        else:
            self.pieces.append(Piece(coords, kind, direction, cutting))

    def add_manoeuvre(self, m: Manoeuvre, kind: Kind, cutting: bool = True) -> None:
        for pts, direction in m.pieces:
            self.add(pts, kind, direction, cutting)

    def line(self, x: float, y0: float, y1: float, kind: Kind, direction: Direction) -> None:
        if abs(y1 - y0) > 1e-9:
            self.add(np.array([[x, y0], [x, y1]]), kind, direction)


@dataclass(frozen=True)
class Mirror:
    """A reflection of the swath frame (x' -> -x' and/or y' -> -y'); its own inverse."""

    fx: float = 1.0
    fy: float = 1.0

    def points(self, pts: np.ndarray) -> NDArray[np.float64]:
        mirrored: NDArray[np.float64] = np.asarray(pts) * np.array([self.fx, self.fy])
        return mirrored

    def swath(self, s: Swath) -> Swath:
        a, b, lo, hi = (s.a, s.b, s.lo, s.hi) if self.fy > 0 else (-s.b, -s.a, -s.hi, -s.lo)
        return Swath(s.x * self.fx, a, b, lo, hi)


@dataclass
class CellPath:
    builder: PathBuilder
    done: int  # how many of the cell's swaths were covered before a line change proved impossible


def _mirrored(swaths: list[Swath], mirror: Mirror, ok: Checker) -> tuple[list[Swath], Checker]:
    canon = [mirror.swath(s) for s in swaths]
    if mirror.fx < 0:
        canon = canon[::-1]
    return canon, (lambda pts: ok(mirror.points(pts)))


def _unmirror(builder: PathBuilder, mirror: Mirror) -> PathBuilder:
    for p in builder.pieces:
        p.coords = mirror.points(p.coords)
    return builder


def round_trip(
    swaths: list[Swath],
    radius: float,
    ok: Checker,
    mirror: Mirror = Mirror(),
    lead: float = 0.0,
    sharpness: float | None = None,
) -> CellPath:
    """The paper's round-trip pattern with planned S-shifts.

    The mower keeps facing +y': forward along line k, then, without a U-turn, backward along line k+1
    (Fig. 9). Each line change is an S-shift of two radius-R arcs, driven in the direction of the next
    line (continuous in curvature with a ``sharpness``, see :func:`s_curve`) and placed :data:`REACH` of
    its length beyond the end of the next line's need interval; the
    current line is extended (or backed up along) as needed; before a reverse S-shift the mower backs
    up at least ``lead`` metres along the line.
    If the field leaves no room there, the shift slides along the lines, and if it fits nowhere the cell
    is cut short (``done``) and the route continues it from a transit.
    """
    sw, check = _mirrored(swaths, mirror, ok)
    out = PathBuilder()
    y = sw[0].a
    for k, s in enumerate(sw):
        up = k % 2 == 0
        if k == len(sw) - 1:
            end = max(s.b, y) if up else min(s.a, y)
            out.line(s.x, y, end, "swath", "forward" if up else "reverse")
            return CellPath(_unmirror(out, mirror), len(sw))
        n = sw[k + 1]
        lat = n.x - s.x
        ls = s_curve_length(lat, radius, sharpness)
        if up:
            # reverse S-shift from (s.x, t) down to (n.x, t - ls)
            want = n.b + REACH * ls
            end = min(max(s.b, want + lead, y), s.hi)
            cand = [min(want, end - lead) - i * 0.5 for i in range(SEARCH_STEPS)]
            cand = [t for t in cand if t - ls >= n.lo - 1e-9 and t >= s.lo - 1e-9]
            shift, t = None, None
            for t in cand:
                m = s_curve(Pose(s.x, t, UP), lat, radius, "reverse", sharpness)
                if check(m.points()):
                    shift = m
                    break
            if shift is None:
                out.line(s.x, y, max(s.b, y), "swath", "forward")
                return CellPath(_unmirror(out, mirror), k + 1)
            assert t is not None  # the shift was found at ``t``
            end = max(end, t + lead)
            out.line(s.x, y, end, "swath", "forward")
            out.line(s.x, end, t, "turn", "reverse")
            out.add_manoeuvre(shift, "turn")
            y = t - ls
        else:
            want = n.a - REACH * ls
            end = max(min(s.a, want, y), s.lo)
            cand = [max(want, end) + i * 0.5 for i in range(SEARCH_STEPS)]
            cand = [t for t in cand if t + ls <= n.hi + 1e-9 and t <= s.hi + 1e-9]
            shift, t = None, None
            for t in cand:
                m = s_curve(Pose(s.x, t, UP), -lat, radius, "forward", sharpness)
                if check(m.points()):
                    shift = m
                    break
            if shift is None:
                out.line(s.x, y, min(s.a, y), "swath", "reverse")
                return CellPath(_unmirror(out, mirror), k + 1)
            assert t is not None  # the shift was found at ``t``
            end = min(end, t)
            out.line(s.x, y, end, "swath", "reverse")
            out.line(s.x, end, t, "turn", "forward")
            out.add_manoeuvre(shift, "turn")
            y = t + ls
    return CellPath(_unmirror(out, mirror), len(sw))


def skip_order(count: int, skip: int) -> list[int]:
    """Line order for boustrophedon with row skipping: blocks of 2*skip lines interleaved
    (0, s, 1, s+1, ...), so consecutive lines are s or s-1 apart and a U-turn of radius R fits between
    them without a bulb. ``skip`` <= 1 gives the plain order."""
    if skip <= 1 or count < 3:
        return list(range(count))
    order: list[int] = []
    start = 0
    while start < count:
        block = min(2 * skip, count - start)
        half = (block + 1) // 2
        for i in range(half):
            order.append(start + i)
            if i + half < block:
                order.append(start + i + half)
        start += block
    return order


def u_turn(end: Pose, goal: Pose, radius: float, ok: Checker) -> Manoeuvre | None:
    """Shortest drivable U-turn between two line ends: a Dubins path, else a three-point turn."""
    for m in dubins_candidates(end, goal, radius, reverse=False):
        if ok(m.points()):
            return m
    h = end[2]
    dx, dy = goal[0] - end[0], goal[1] - end[1]
    lateral = -math.sin(h) * dx + math.cos(h) * dy
    along = math.cos(h) * dx + math.sin(h) * dy
    m = k_turn(end, lateral, along, radius)
    if all(ok(p) for p, _ in m.pieces):
        return m
    return None


def boustrophedon(swaths: list[Swath], radius: float, ok: Checker, mirror: Mirror = Mirror()) -> CellPath:
    """Back and forth along the lines with forward U-turns in the headland.

    When 2R exceeds the line spacing the lines are visited in :func:`skip_order`, so most turns are
    simple arc-straight-arc Dubins turns; the rest are Dubins or three-point turns. A turn that does not
    fit is slid back along both lines (leaving a little uncut at their ends, still covered by the
    headland) before the cell is cut short.
    """
    sw, check = _mirrored(swaths, mirror, ok)
    spacing = abs(sw[1].x - sw[0].x) if len(sw) > 1 else 1.0
    skip = math.ceil(2 * radius / spacing - 1e-9) + 1 if spacing > 0 else 1
    order = skip_order(len(sw), skip)
    out = PathBuilder()
    s = sw[order[0]]
    y = s.a
    for idx, k in enumerate(order):
        s = sw[k]
        up = idx % 2 == 0
        end = s.b if up else s.a
        if idx == len(order) - 1:
            out.line(s.x, y, end, "swath", "forward")
            return CellPath(_unmirror(out, mirror), len(sw))
        n = sw[order[idx + 1]]
        sign = 1.0 if up else -1.0
        turn = None
        for back in np.arange(0.0, 6.0 * radius + 1e-9, 0.5):
            e = float(end - sign * back)
            g = float((n.b if up else n.a) - sign * back)
            if (e - y) * sign < 0 or ((n.a if up else n.b) - g) * sign > 0:
                break  # slid back past the start of this line or past the far end of the next one
            turn = u_turn(Pose(s.x, e, UP if up else DOWN), Pose(n.x, g, DOWN if up else UP), radius, check)
            if turn is not None:
                break
        if turn is None:
            out.line(s.x, y, end, "swath", "forward")
            return CellPath(_unmirror(out, mirror), idx + 1)
        out.line(s.x, y, e, "swath", "forward")
        out.add_manoeuvre(turn, "turn")
        y = g
    return CellPath(_unmirror(out, mirror), len(sw))
