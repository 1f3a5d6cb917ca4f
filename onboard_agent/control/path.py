"""A leg of the plan as a polyline the trackers can query cheaply.

Arc length ``s`` grows in the direction of travel (for a reverse leg too). The cross-track error ``e`` is
positive when the point lies to the left of the direction of travel (the seed paper's sign convention).
Projections search a moving window of edges around a hint instead of the whole polyline, so a query costs the
same on a 10 m leg and a 10 km one.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from onboard_agent.plan import Leg


@dataclass(frozen=True)
class Projection:
    s: float  # arc length of the foot point (may run past either end on the end edges)
    e: float  # signed cross-track error, left of travel positive
    heading: float  # travel direction of the path at the foot (rad, from +x counter-clockwise)
    curvature: float  # signed curvature at the foot in the travel frame (1/m, left turn positive)
    edge: int  # edge index of the foot
    x: float
    y: float


def wrap_angle(a: float) -> float:
    """Wrap to (-pi, pi]."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


class LegPath:
    """Polyline geometry of one leg with arc length, edge headings and vertex curvature."""

    def __init__(self, leg: Leg, window_back_m: float = 2.0, window_ahead_m: float = 6.0) -> None:
        pts = np.asarray(leg.points, dtype=float)
        d = np.diff(pts, axis=0)
        lengths = np.hypot(d[:, 0], d[:, 1])
        self.leg = leg
        self.direction = leg.direction
        self.x0 = pts[:-1, 0].copy()
        self.y0 = pts[:-1, 1].copy()
        self.ux = d[:, 0] / lengths
        self.uy = d[:, 1] / lengths
        self.lengths = lengths
        self.s0 = np.concatenate(([0.0], np.cumsum(lengths)[:-1]))
        self.total = float(np.sum(lengths))
        self.edge_heading = np.arctan2(d[:, 1], d[:, 0])
        self._s0_list = self.s0.tolist()
        # vertex curvature from the heading change over the mean of the adjacent edge lengths
        turn = np.array([wrap_angle(float(a)) for a in np.diff(self.edge_heading)])
        k_inner = turn / (0.5 * (lengths[:-1] + lengths[1:])) if len(turn) else np.zeros(0)
        # edge curvature: mean of its two end vertices (end vertices of the leg count as straight)
        kv = np.concatenate(([0.0], k_inner, [0.0]))
        self.edge_curvature = 0.5 * (kv[:-1] + kv[1:])
        self.n_edges = len(lengths)
        # arc length at which each plan segment of the leg starts
        self.segment_start: dict[int, float] = {}
        for i, seg in enumerate(leg.edge_segment.tolist()):
            self.segment_start.setdefault(int(seg), float(self.s0[i]))
        self.window_back_m = window_back_m
        self.window_ahead_m = window_ahead_m

    def _window(self, hint: int | None) -> tuple[int, int]:
        if hint is None:
            return 0, self.n_edges
        hint = min(max(hint, 0), self.n_edges - 1)
        s_h = self._s0_list[hint]
        lo = max(bisect.bisect_right(self._s0_list, s_h - self.window_back_m) - 1, 0)
        hi = min(bisect.bisect_right(self._s0_list, s_h + self.window_ahead_m) + 1, self.n_edges)
        return lo, max(hi, lo + 1)

    def project(self, x: float, y: float, hint: int | None = None) -> Projection:
        """Nearest point of the leg to ``(x, y)``; ``hint`` (an edge index) restricts the search window."""
        lo, hi = self._window(hint)
        px = x - self.x0[lo:hi]
        py = y - self.y0[lo:hi]
        ux = self.ux[lo:hi]
        uy = self.uy[lo:hi]
        t = px * ux + py * uy
        t_clip = np.clip(t, 0.0, self.lengths[lo:hi])
        if lo == 0:
            t_clip[0] = min(t[0], t_clip[0])  # allow running before the start
        if hi == self.n_edges:
            t_clip[-1] = max(t[-1], t_clip[-1])  # and past the end
        dx = px - t_clip * ux
        dy = py - t_clip * uy
        k = int(np.argmin(dx * dx + dy * dy))
        i = lo + k
        tk = float(t_clip[k])
        uxi, uyi = float(ux[k]), float(uy[k])
        e = uxi * float(py[k]) - uyi * float(px[k])
        return Projection(
            s=self._s0_list[i] + tk,
            e=e,
            heading=float(self.edge_heading[i]),
            curvature=float(self.edge_curvature[i]),
            edge=i,
            x=float(self.x0[i]) + tk * uxi,
            y=float(self.y0[i]) + tk * uyi,
        )

    def edge_at(self, s: float) -> int:
        return min(max(bisect.bisect_right(self._s0_list, s) - 1, 0), self.n_edges - 1)

    def point_at(self, s: float) -> tuple[float, float, float]:
        """Point and travel heading at arc length ``s``, extrapolating straight beyond the ends."""
        i = self.edge_at(s)
        t = s - self._s0_list[i]
        ux, uy = float(self.ux[i]), float(self.uy[i])
        return float(self.x0[i]) + t * ux, float(self.y0[i]) + t * uy, float(self.edge_heading[i])

    def curvature_at(self, s: float) -> float:
        return float(self.edge_curvature[self.edge_at(s)])

    def segment_of_edge(self, edge: int) -> int:
        """Index into ``Plan.segments`` of the segment that owns ``edge``."""
        return int(self.leg.edge_segment[edge])
