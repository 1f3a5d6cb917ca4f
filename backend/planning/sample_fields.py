"""Sample fields in local metres, of the kinds mowers meet on golf courses and in parks, that the planner
is measured and tested on (bench/bench_planner.py, tests/backend/planning):

- the seed paper's field (its Fig. 11 polygon, 13 500 m2), :data:`PAPER_FIELD`;
- fairway-like fields: a curved centre line with a width that swells into lobes on either side, rounded
  ends, 100-300 vertices, bunkers (exclusion zones) cut out, two of them 3 m apart, 1-3 ha;
- small lawns: the 40 x 25 m rectangle with and without a 3 x 3 m obstacle, a kidney-shaped park lawn;
- seam fields: two long arms at an angle, each mowed at its own swath angle, so that the two patterns
  meet along a seam between cells.

Every shape is deterministic (no random numbers), so figures are comparable between runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray
from shapely import affinity
from shapely.geometry import Point, Polygon, box

# The seed paper's field (Fig. 11): its corners in metres, the first edge on the y axis as eq. (4) puts it.
PAPER_FIELD: tuple[tuple[float, float], ...] = (
    (0.0, 0.0),
    (0.0, 50.0),
    (50.0, 100.0),
    (120.0, 50.0),
    (150.0, 0.0),
    (50.0, -50.0),
)


def paper_field() -> Polygon:
    """The seed paper's field as a polygon (13 500 m2)."""
    return Polygon(PAPER_FIELD)


def _centre(points: Sequence[tuple[float, float]], n: int) -> tuple[np.ndarray, np.ndarray]:
    """A smooth centre line through ``points`` (Catmull-Rom), sampled at ``n`` points, with unit normals."""
    p = np.asarray(points, dtype=float)
    p = np.vstack([2 * p[0] - p[1], p, 2 * p[-1] - p[-2]])
    out = []
    for i in range(1, len(p) - 2):
        p0, p1, p2, p3 = p[i - 1], p[i], p[i + 1], p[i + 2]
        for t in np.linspace(0.0, 1.0, 40, endpoint=False):
            out.append(
                0.5
                * (
                    2 * p1
                    + (-p0 + p2) * t
                    + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t * t
                    + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3
                )
            )
    out.append(p[-2])
    line = np.array(out)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])
    at = np.linspace(0.0, s[-1], n)
    c = np.column_stack([np.interp(at, s, line[:, 0]), np.interp(at, s, line[:, 1])])
    d = np.gradient(c, axis=0)
    d /= np.hypot(d[:, 0], d[:, 1])[:, None]
    return c, np.column_stack([-d[:, 1], d[:, 0]])


def _bumps(t: np.ndarray, lobes: Sequence[tuple[float, float, float]]) -> np.ndarray:
    """Extra half-width at parameter ``t`` in [0, 1]: smooth bumps (centre, height m, spread)."""
    out = np.zeros_like(t)
    for c, h, s in lobes:
        out += h * np.exp(-(((t - c) / s) ** 2))
    return out


def fairway(
    centre: Sequence[tuple[float, float]],
    half_width: float,
    left: Sequence[tuple[float, float, float]] = (),
    right: Sequence[tuple[float, float, float]] = (),
    vertices: int = 200,
    bunkers: Sequence[Polygon] = (),
) -> Polygon:
    """A fairway: the centre line widened by ``half_width`` plus lobes on each side, rounded at both ends
    (about ``vertices`` vertices in all), with ``bunkers`` cut out."""
    n_end = max(6, vertices // 12)
    n_side = (vertices - 2 * n_end) // 2
    c, nrm = _centre(centre, n_side)
    t = np.linspace(0.0, 1.0, n_side)
    wl = half_width + _bumps(t, left)
    wr = half_width + _bumps(t, right)
    side_l = c + nrm * wl[:, None]
    side_r = c - nrm * wr[:, None]

    def cap(i: int, sign: float) -> np.ndarray:
        # a half ellipse from the right side to the left side around the end of the centre line
        d = sign * np.array([nrm[i, 1], -nrm[i, 0]])
        a = np.linspace(0.0, math.pi, n_end + 2)[1:-1]
        r = 0.5 * (wl[i] + wr[i])
        mid = c[i] + nrm[i] * (wl[i] - wr[i]) / 2
        end: NDArray[np.float64] = mid + np.outer(np.cos(a), -nrm[i] * r * sign)
        end += np.outer(np.sin(a), d * 0.6 * r)
        return end

    ring = np.vstack([side_r, cap(-1, 1.0), side_l[::-1], cap(0, -1.0)])
    outer = Polygon(ring)
    if not outer.is_valid:
        raise ValueError("fairway outline crosses itself")
    holes = [b.exterior.coords for b in bunkers]
    return Polygon(outer.exterior.coords, holes)


def bunker(x: float, y: float, a: float, b: float, rot_deg: float = 0.0, n: int = 24) -> Polygon:
    """An elliptic bunker with half axes ``a`` and ``b``, rotated ``rot_deg`` counter-clockwise."""
    th = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    r = math.radians(rot_deg)
    ex, ey = a * np.cos(th), b * np.sin(th)
    xs = x + ex * math.cos(r) - ey * math.sin(r)
    ys = y + ex * math.sin(r) + ey * math.cos(r)
    return Polygon(np.column_stack([xs, ys]))


def fairway_dogleg_lobe() -> Polygon:
    """About 1.9 ha, 270 vertices, a dogleg with a wide lobe on its outer side and one bunker in it."""
    return fairway(
        [(0, 0), (90, 10), (170, 40), (220, 95), (240, 160)],
        half_width=24.0,
        left=[(0.55, 8.0, 0.12)],
        right=[(0.62, 26.0, 0.09), (0.2, 6.0, 0.08)],
        vertices=270,
        bunkers=[bunker(195, 40, 9.0, 5.0, 35)],
    )


def fairway_three_bunkers() -> Polygon:
    """About 0.9 ha, 160 vertices, a gentle S with three bunkers, two of them 3 m apart."""
    b1 = bunker(60, 8, 6.0, 4.0, 10)
    b2 = bunker(60 + 6.0 + 3.0 + 5.0, 9, 5.0, 3.5, -5)  # ellipses on a common axis: about 3 m apart
    b3 = bunker(140, -6, 5.0, 3.0, 60)
    return fairway(
        [(0, 0), (60, 8), (120, -4), (190, 6)],
        half_width=20.0,
        left=[(0.3, 5.0, 0.1)],
        right=[(0.75, 7.0, 0.1)],
        vertices=160,
        bunkers=[b1, b2, b3],
    )


def fairway_two_lobes() -> Polygon:
    """About 2.4 ha, 220 vertices, long and curved, lobes on both sides and four bunkers."""
    return fairway(
        [(0, 0), (80, -20), (170, -10), (250, 30), (320, 40)],
        half_width=30.0,
        left=[(0.35, 18.0, 0.08), (0.8, 10.0, 0.06)],
        right=[(0.55, 16.0, 0.1)],
        vertices=220,
        bunkers=[
            bunker(60, -30, 7.0, 4.0, 20),
            bunker(72, -33, 3.0, 2.0, 0),
            bunker(180, 15, 8.0, 5.0, -20),
            bunker(280, 40, 4.0, 4.0, 0),
        ],
    )


def lawn() -> Polygon:
    """The 40 x 25 m rectangle (0.1 ha)."""
    return box(0, 0, 40, 25)


def lawn_obstacle() -> Polygon:
    """The 40 x 25 m rectangle with a 3 x 3 m obstacle in it."""
    return Polygon(lawn().exterior.coords, [box(22, 9, 25, 12).exterior.coords])


def park_lawn() -> Polygon:
    """A kidney-shaped park lawn of about 0.35 ha with a tree and a bench."""
    outer = Point(0, 0).buffer(38, quad_segs=24).difference(Point(30, 30).buffer(26, quad_segs=24))
    outer = outer.buffer(-3, quad_segs=8).buffer(3, quad_segs=8)
    tree = Point(-12, -8).buffer(1.5, quad_segs=6)
    bench = box(8, -24, 12, -22)
    return Polygon(outer.exterior.coords, [tree.exterior.coords, bench.exterior.coords])


def seam_field(bend_deg: float = 70.0, arm_m: float = 200.0, width_m: float = 45.0) -> Polygon:
    """Two arms ``arm_m`` long and ``width_m`` wide, the second turned ``bend_deg`` from the first at
    their joint (1.7 ha as given): a long arm each way, so each gets its own swath angle and the two
    meet along a seam."""
    first = box(0, 0, arm_m, width_m)
    second = affinity.rotate(box(arm_m, 0, 2 * arm_m, width_m), bend_deg, origin=(arm_m, 0))
    out = first.union(second)
    if not isinstance(out, Polygon):
        raise ValueError("the two arms do not make one field")
    return out


FAIRWAYS: dict[str, Callable[[], Polygon]] = {
    "fairway 1.9 ha dogleg, lobe, 1 bunker": fairway_dogleg_lobe,
    "fairway 0.9 ha, 3 bunkers (2 at 3 m)": fairway_three_bunkers,
    "fairway 2.4 ha, 2 lobes, 4 bunkers": fairway_two_lobes,
}
LAWNS: dict[str, Callable[[], Polygon]] = {
    "lawn 40 x 25 m": lawn,
    "lawn 40 x 25 m, 3 x 3 m obstacle": lawn_obstacle,
    "park lawn 0.35 ha, tree, bench": park_lawn,
}
SEAMS: dict[str, Callable[[], Polygon]] = {
    "seam field 1.7 ha, arms at 70 deg": seam_field,
}
