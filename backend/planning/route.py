"""Routing: driving the headland loops, ordering the cells and planning transits between them.

Transits stay inside the region the cutter centre may use (so they never leave the field nor cross an
exclusion zone) and keep curvature radius >= R: a forward or reverse Dubins path, else one through a
waypoint on a headland loop, which is itself a drivable road around the field and every obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import shapely

from backend.planning.geometry import straight
from backend.planning.turns import Manoeuvre, Pose, dubins_candidates, s_curve_length

Checker = Callable[[np.ndarray], bool]
#: lengths of the straight a transit may start with to get out of a corner (m)
BACK_OUT_M = (2.0, 4.0, 8.0, 16.0)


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
    return pts[keep]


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
    ) -> None:
        """``ok``: whether a sampled path stays inside; ``inside``, if given: whether some points all lie
        inside (a quick test that rules out paths before they are sampled)."""
        self.ok = ok
        self.inside = inside
        self.radius = radius
        poses = []
        for ring in roads:
            length = float(np.hypot(*np.diff(ring, axis=0).T).sum())
            for d in np.arange(0.0, length, spacing):
                (x, y, h), _ = ring_pose(ring, d)
                poses.append(Pose(x, y, h))
                poses.append(Pose(x, y, h + math.pi))
        self.waypoints = np.array(poses) if poses else np.empty((0, 3))

    def direct(self, p: Pose, q: Pose) -> Manoeuvre | None:
        """Shortest forward or reverse Dubins path from p to q that stays inside."""
        for m in dubins_candidates(p, q, self.radius, inside=self.inside):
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
        for d in BACK_OUT_M:
            for direction, sign in (("reverse", -1.0), ("forward", 1.0)):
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
        cost = np.hypot(w[:, 0] - p[0], w[:, 1] - p[1]) + np.hypot(w[:, 0] - q[0], w[:, 1] - q[1])
        best = None
        for i in np.argsort(cost, kind="stable")[:tries]:
            if best is not None and cost[i] >= best.length:
                break  # the straight distance through this waypoint and all later ones is no shorter
            wp = Pose(*map(float, w[i]))
            a = self.direct(p, wp)
            if a is None:
                continue
            b = self.direct(wp, q)
            if b is None:
                continue
            cand = Manoeuvre(a.pieces + b.pieces)
            if best is None or cand.length < best.length:
                best = cand
        return best


def shift_to_loop(p: Pose, ring: np.ndarray, lateral: float, radius: float, ok: Checker):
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
