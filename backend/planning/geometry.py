"""Small geometric helpers: the paper's coordinate transform and sampled curves.

Headings are mathematical angles in radians (counter-clockwise from +x) in whatever frame the caller works
in; the planner works in the swath frame of eq. (4), where swaths run along +y'.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeVar

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

#: Spacing of sampled points on curves (the contract asks for 0.25 m or finer).
CURVE_STEP_M = 0.2

G = TypeVar("G", bound=BaseGeometry)


class SwathFrame:
    """The regional frame o'-x'y' of the paper's eq. (4).

    ``x' = cos(g) (x - x0) - sin(g) (y - y0)``, ``y' = sin(g) (x - x0) + cos(g) (y - y0)``, with g the
    angle between the y axis and the y' axis, clockwise positive. The swath lines are x' = const, so
    swaths run along the compass bearing g.
    """

    def __init__(self, origin: Sequence[float] | np.ndarray, angle_deg: float) -> None:
        self.x0, self.y0 = float(origin[0]), float(origin[1])
        self.angle_deg = float(angle_deg)
        g = math.radians(angle_deg)
        self.c, self.s = math.cos(g), math.sin(g)

    def to_local(self, xy: np.ndarray) -> np.ndarray:
        """Field frame -> swath frame, eq. (4)."""
        xy = np.asarray(xy, dtype=float)
        dx, dy = xy[..., 0] - self.x0, xy[..., 1] - self.y0
        return np.stack([self.c * dx - self.s * dy, self.s * dx + self.c * dy], axis=-1)

    def to_field(self, xy: np.ndarray) -> np.ndarray:
        """Swath frame -> field frame, the inverse of eq. (4)."""
        xy = np.asarray(xy, dtype=float)
        xp, yp = xy[..., 0], xy[..., 1]
        return np.stack([self.c * xp + self.s * yp + self.x0, -self.s * xp + self.c * yp + self.y0], axis=-1)

    def geom_to_local(self, geom: G) -> G:
        return shapely.transform(geom, self.to_local)

    def geom_to_field(self, geom: G) -> G:
        return shapely.transform(geom, self.to_field)


def quad_segs_for(radius: float, step: float = CURVE_STEP_M) -> int:
    """Segments per quarter circle so that buffered arcs of ``radius`` have chords of ``step`` or less."""
    return max(8, math.ceil(radius * math.pi / 2 / step))


def arc(
    x: float, y: float, heading: float, radius: float, sweep: float, step: float = CURVE_STEP_M
) -> tuple[NDArray[np.float64], float]:
    """Points of a circular arc starting at pose (x, y, heading); ``sweep`` > 0 turns left.

    Returns (points, end_heading); points include both ends and are at most ``step`` apart.
    """
    sigma = 1.0 if sweep >= 0 else -1.0
    cx, cy = x - sigma * radius * math.sin(heading), y + sigma * radius * math.cos(heading)
    n = max(2, math.ceil(radius * abs(sweep) / step) + 1)
    phi = heading - sigma * math.pi / 2 + sigma * np.linspace(0.0, abs(sweep), n)
    pts = np.column_stack([cx + radius * np.cos(phi), cy + radius * np.sin(phi)])
    pts[0] = (x, y)
    return pts, heading + sigma * abs(sweep)


def straight(x: float, y: float, heading: float, length: float, step: float = CURVE_STEP_M) -> np.ndarray:
    """A straight piece sampled every ``step`` metres (manoeuvres are sampled densely throughout)."""
    n = max(2, math.ceil(abs(length) / step) + 1)
    t = np.linspace(0.0, length, n)
    return np.column_stack([x + t * math.cos(heading), y + t * math.sin(heading)])


def join(parts: list[np.ndarray]) -> np.ndarray:
    """Concatenate polylines that share their end points."""
    out = [parts[0]]
    for p in parts[1:]:
        last = out[-1][-1]
        same = len(p) and abs(p[0][0] - last[0]) <= 1e-9 and abs(p[0][1] - last[1]) <= 1e-9
        out.append(p[1:] if same else p)
    return np.vstack(out)


def polyline_length(pts: np.ndarray) -> float:
    return float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0
