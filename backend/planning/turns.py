"""Line changes and turns with curvature radius >= R.

- :func:`s_curve`: the S-shift that moves the mower sideways onto the next line without a U-turn (two
  opposite arcs of radius R, or with a sharpness: the continuous-curvature shift of :mod:`clothoid`,
  clothoids between the straight and the arcs so that the steering never has to jump). It is how the
  paper's round-trip pattern (forward along one line, backward along the next) changes lines with a
  mower whose R exceeds W/2, planned rather than left to the controller.
- :func:`dubins`: the shortest forward paths between two poses (Dubins 1957, words LSL, RSR, LSR, RSL,
  RLR, LRL), used for U-turns between swaths and for transits.
- :func:`k_turn`: a three-point turn (forward arc, reverse straight, forward arc) for a U-turn to a line
  closer than 2R, where no forward path of radius R exists without a wide bulb.

Every function returns a :class:`Manoeuvre`: pieces of constant driving direction, each an (N, 2) array.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from backend.planning.clothoid import cc_shift_length, cc_shift_points
from backend.planning.geometry import CURVE_STEP_M, arc, join, polyline_length, straight
from protocol.plan_format import Direction


class Pose(NamedTuple):
    """Where the mower is and which way it faces: metres in the frame at hand, heading in radians
    counter-clockwise from +x. A tuple, so ``x, y, h = pose`` and ``pose[:2]`` work as well."""

    x: float
    y: float
    heading: float


@dataclass
class Manoeuvre:
    pieces: list[tuple[np.ndarray, Direction]]

    @property
    def length(self) -> float:
        return sum(polyline_length(p) for p, _ in self.pieces)

    @property
    def cusps(self) -> int:
        return sum(1 for a, b in zip(self.pieces, self.pieces[1:], strict=False) if a[1] != b[1])

    def points(self) -> np.ndarray:
        return join([p for p, _ in self.pieces])


def s_curve_length(lateral: float, radius: float, sharpness: float | None = None) -> float:
    """Distance along the line that an S-shift of ``lateral`` metres takes with radius R (and, if given,
    curvature changing by at most ``sharpness`` per metre)."""
    if sharpness:
        return cc_shift_length(lateral, radius, sharpness)
    lat = abs(lateral)
    if lat <= 2 * radius:
        theta = math.acos(1 - lat / (2 * radius))
        return 2 * radius * math.sin(theta)
    return 2 * radius


def s_curve(
    pose: Pose,
    lateral: float,
    radius: float,
    direction: Direction = "forward",
    sharpness: float | None = None,
) -> Manoeuvre:
    """S-shift from ``pose`` to the parallel line ``lateral`` metres to the left of the motion direction.

    With ``sharpness`` (1/m2) the curvature is continuous: clothoids of that sharpness lead from the
    straight into the arcs and from one arc into the other (:func:`clothoid.cc_shift_points`).

    For ``direction='reverse'`` the mower keeps its heading and moves backwards: the curve is laid along
    the opposite of the heading and ``lateral`` is measured to the left of that motion.
    """
    x, y, h = pose
    motion = h if direction == "forward" else h + math.pi
    sigma = 1.0 if lateral >= 0 else -1.0
    lat = abs(lateral)
    if lat < 1e-9:
        return Manoeuvre([(straight(x, y, motion, 0.0), direction)])
    if sharpness:
        local = cc_shift_points(lateral, radius, sharpness)
        c, s = math.cos(motion), math.sin(motion)
        pts = np.column_stack([x + c * local[:, 0] - s * local[:, 1], y + s * local[:, 0] + c * local[:, 1]])
        pts[0] = (x, y)
        return Manoeuvre([(pts, direction)])
    if lat <= 2 * radius:
        theta = math.acos(1 - lat / (2 * radius))
        a1, h1 = arc(x, y, motion, radius, sigma * theta)
        a2, _ = arc(a1[-1, 0], a1[-1, 1], h1, radius, -sigma * theta)
        pts = join([a1, a2])
    else:
        a1, h1 = arc(x, y, motion, radius, sigma * math.pi / 2)
        mid = straight(a1[-1, 0], a1[-1, 1], h1, lat - 2 * radius)
        a2, _ = arc(mid[-1, 0], mid[-1, 1], h1, radius, -sigma * math.pi / 2)
        pts = join([a1, mid, a2])
    return Manoeuvre([(pts, direction)])


def _mod2pi(a: float) -> float:
    return a % (2 * math.pi)


def _dubins_words(alpha: float, beta: float, d: float) -> dict[str, tuple[float, float, float]]:
    """Normalised Dubins word parameters (Shkel and Lumelsky 2001) for unit radius."""
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    cab = math.cos(alpha - beta)
    words: dict[str, tuple[float, float, float]] = {}
    p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)
    if p2 >= 0:
        t1 = math.atan2(cb - ca, d + sa - sb)
        words["LSL"] = (_mod2pi(-alpha + t1), math.sqrt(p2), _mod2pi(beta - t1))
    p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)
    if p2 >= 0:
        t1 = math.atan2(ca - cb, d - sa + sb)
        words["RSR"] = (_mod2pi(alpha - t1), math.sqrt(p2), _mod2pi(-beta + t1))
    p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        t1 = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        words["LSR"] = (_mod2pi(-alpha + t1), p, _mod2pi(-_mod2pi(beta) + t1))
    p2 = d * d - 2 + 2 * cab - 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        t1 = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        words["RSL"] = (_mod2pi(alpha - t1), p, _mod2pi(beta - t1))
    c = (6.0 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8.0
    if abs(c) <= 1:
        p = _mod2pi(2 * math.pi - math.acos(c))
        t = _mod2pi(alpha - math.atan2(ca - cb, d - sa + sb) + p / 2)
        words["RLR"] = (t, p, _mod2pi(alpha - beta - t + p))
    c = (6.0 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8.0
    if abs(c) <= 1:
        p = _mod2pi(2 * math.pi - math.acos(c))
        t = _mod2pi(-alpha - math.atan2(ca - cb, d + sa - sb) + p / 2)
        words["LRL"] = (t, p, _mod2pi(_mod2pi(beta) - alpha - t + p))
    return words


def _trace(start: Pose, word: str, params: tuple[float, float, float], radius: float) -> np.ndarray:
    x, y, h = start
    parts = []
    for letter, value in zip(word, params, strict=True):
        if value * radius < 1e-6:
            continue
        if letter == "S":
            seg = straight(x, y, h, value * radius)
        else:
            seg, h = arc(x, y, h, radius, value if letter == "L" else -value)
        parts.append(seg)
        x, y = seg[-1]
    return join(parts) if parts else np.array([[x, y], [x, y]])


def key_points(start: Pose, word: str, params: tuple[float, float, float], radius: float) -> np.ndarray:
    """A few points on a Dubins word, computed without sampling it: the ends and middle of every piece,
    and the quarter points of its arcs. Each lies on the path, so a path with one of them outside a
    region does not fit in it."""
    x, y, h = start
    out = []
    for letter, value in zip(word, params, strict=True):
        length = value * radius
        if length < 1e-6:
            continue
        if letter == "S":
            for f in (0.5, 1.0):
                out.append((x + f * length * math.cos(h), y + f * length * math.sin(h)))
            x, y = out[-1]
            continue
        sigma = 1.0 if letter == "L" else -1.0
        cx, cy = x - sigma * radius * math.sin(h), y + sigma * radius * math.cos(h)
        for f in (0.25, 0.5, 0.75, 1.0):
            phi = h - sigma * math.pi / 2 + sigma * f * value
            out.append((cx + radius * math.cos(phi), cy + radius * math.sin(phi)))
        x, y = out[-1]
        h += sigma * value
    return np.array(out) if out else np.array([[x, y]])


def dubins_words(
    start: Pose, goal: Pose, radius: float
) -> list[tuple[float, str, tuple[float, float, float]]]:
    """(length, word, parameters) of every Dubins word from ``start`` to ``goal``, shortest first."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    d = math.hypot(dx, dy) / radius
    theta = _mod2pi(math.atan2(dy, dx)) if d > 1e-12 else 0.0
    alpha, beta = _mod2pi(start[2] - theta), _mod2pi(goal[2] - theta)
    words = [(sum(p) * radius, w, p) for w, p in _dubins_words(alpha, beta, d).items()]
    return sorted(words, key=lambda t: (t[0], t[1]))


def trace_word(
    start: Pose, goal: Pose, word: str, params: tuple[float, float, float], radius: float
) -> np.ndarray | None:
    """Sample a Dubins word; None if it does not end at ``goal`` (a degenerate solution)."""
    pts = _trace(start, word, params, radius)
    d = math.hypot(goal[0] - start[0], goal[1] - start[1]) / radius
    if math.hypot(pts[-1, 0] - goal[0], pts[-1, 1] - goal[1]) > max(1e-6, 1e-6 * radius * (1 + d)):
        return None
    pts[-1] = goal[:2]
    return pts


def dubins_candidates(
    start: Pose,
    goal: Pose,
    radius: float,
    reverse: bool = True,
    inside: Callable[[np.ndarray], bool] | None = None,
    max_reverse: float = math.inf,
) -> Iterator[Manoeuvre]:
    """Forward (and all-reverse) Dubins paths from ``start`` to ``goal``, shortest first, sampled lazily.

    A reverse path is a forward path from goal to start driven backwards, so the body keeps the
    headings of both poses; one longer than ``max_reverse`` metres is not offered (reversing is for
    short manoeuvres: the mower backs up slowly and sees least behind it). With ``inside`` (whether all
    of some points lie in the allowed region), a word whose :func:`key_points` do not is skipped
    without being sampled.
    """
    cands = [(length, 0, w, p) for length, w, p in dubins_words(start, goal, radius)]
    if reverse:
        cands += [
            (length, 1, w, p) for length, w, p in dubins_words(goal, start, radius) if length <= max_reverse
        ]
    cands.sort(key=lambda c: (c[0], c[1], c[2]))
    for _, backwards, word, params in cands:
        if inside is not None and not inside(key_points(goal if backwards else start, word, params, radius)):
            continue
        if backwards:
            pts = trace_word(goal, start, word, params, radius)
            if pts is not None:
                yield Manoeuvre([(pts[::-1].copy(), "reverse")])
        else:
            pts = trace_word(start, goal, word, params, radius)
            if pts is not None:
                yield Manoeuvre([(pts, "forward")])


def dubins(start: Pose, goal: Pose, radius: float) -> list[Manoeuvre]:
    """All valid forward Dubins paths from ``start`` to ``goal``, shortest first."""
    return list(dubins_candidates(start, goal, radius, reverse=False))


def k_turn(start: Pose, lateral: float, along: float, radius: float) -> Manoeuvre:
    """Three-point U-turn onto the opposite heading, ``lateral`` metres to the left (negative: right).

    ``along`` is how far ahead (along the start heading) the goal lies. Pieces: an optional forward
    straight, a forward quarter arc, a reverse straight of 2R - |lateral|, a forward quarter arc, an
    optional forward straight.
    """
    x, y, h = start
    sigma = 1.0 if lateral >= 0 else -1.0
    pieces: list[tuple[np.ndarray, Direction]] = []
    if along > 1e-9:
        s = straight(x, y, h, along)
        x, y = s[-1]
        pieces.append((s, "forward"))
    a1, h1 = arc(x, y, h, radius, sigma * math.pi / 2)
    back = 2 * radius - abs(lateral)
    s = straight(a1[-1, 0], a1[-1, 1], h1, -back)
    a2, h2 = arc(s[-1, 0], s[-1, 1], h1, radius, sigma * math.pi / 2)
    if pieces:
        pieces[0] = (join([pieces[0][0], a1]), "forward")
    else:
        pieces.append((a1, "forward"))
    if back > 1e-9:
        pieces.append((s, "reverse"))
        pieces.append((a2, "forward"))
    else:
        pieces[-1] = (join([pieces[-1][0], s, a2]), "forward")
    if along < -1e-9:
        tail = straight(a2[-1, 0], a2[-1, 1], h2, -along)
        pieces[-1] = (join([pieces[-1][0], tail]), "forward")
    return Manoeuvre(pieces)


__all__ = [
    "CURVE_STEP_M",
    "Manoeuvre",
    "Pose",
    "dubins",
    "dubins_candidates",
    "k_turn",
    "s_curve",
    "s_curve_length",
]
