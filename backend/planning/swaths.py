"""Swath lines x' = kW and their intersections with the region's boundary lines, eqs. (5)-(6).

In the regional frame of eq. (4) the boundary line L_i through (x'_i, y'_i) and (x'_{i+1}, y'_{i+1}) is

    (y'_i - y'_{i+1}) x' + (x'_{i+1} - x'_i) y' + (x'_i y'_{i+1} - x'_{i+1} y'_i) = 0      (5)

and eq. (6) is the same line closing the ring (from the last vertex back to the first). A swath line G_k is
x' = kW; substituting it into (5) gives the y' of each crossing. For a convex polygon there are two
crossings per line and the swath is the segment between them, as in the paper; here every ring (outer
boundary and holes) is used and the sorted crossings are paired, so a line that meets an exclusion zone
yields several intervals. All lines and all edges are solved at once with numpy.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry.base import BaseGeometry

from backend.planning.headland import polygons_of


def boundary_edges(region: BaseGeometry) -> np.ndarray:
    """All boundary edges of a (multi)polygon as an (E, 4) array x_i, y_i, x_{i+1}, y_{i+1}.

    Each ring is closed, so its last row is the closing edge of eq. (6).
    """
    rows = []
    for poly in polygons_of(region):
        for ring in [poly.exterior, *poly.interiors]:
            c = np.asarray(ring.coords)
            rows.append(np.hstack([c[:-1], c[1:]]))
    return np.vstack(rows) if rows else np.empty((0, 4))


def interval_arrays(edges: np.ndarray, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every y' interval inside the region on the lines x' = xs[k] (eq. (5) solved), as three flat
    arrays: the line's index k, and the interval's ends a < b, ordered by line and then by y'."""
    xs = np.asarray(xs, dtype=float)
    if len(edges) == 0 or len(xs) == 0:
        return np.empty(0, dtype=int), np.empty(0), np.empty(0)
    xi, yi, xj, yj = edges.T
    # half-open test so a line through a vertex crosses exactly one of its two edges
    lo, hi = np.minimum(xi, xj), np.maximum(xi, xj)
    hit = (xs[:, None] >= lo[None, :]) & (xs[:, None] < hi[None, :])
    k, e = np.nonzero(hit)
    a = yi[e] - yj[e]
    b = xj[e] - xi[e]
    c = xi[e] * yj[e] - xj[e] * yi[e]
    y = -(a * xs[k] + c) / b  # eq. (5) with x' = kW; b != 0 because the edge spans the line
    order = np.lexsort((y, k))
    k, y = k[order], y[order]
    # pair the sorted crossings of each line (an odd last one, from a numerical near-miss, is dropped)
    starts = np.searchsorted(k, np.arange(len(xs) + 1))
    count = np.diff(starts)
    rank = np.arange(len(k)) - starts[k]
    i = np.nonzero((rank % 2 == 0) & (rank < count[k] - count[k] % 2))[0]
    lines, ya, yb = k[i], y[i], y[i + 1]
    keep = yb - ya > 1e-9
    return lines[keep], ya[keep], yb[keep]


def line_intervals(edges: np.ndarray, xs: np.ndarray) -> list[np.ndarray]:
    """For each line x' = xs[k], the (n_k, 2) array of y' intervals inside the region (eq. (5) solved)."""
    lines, ya, yb = interval_arrays(edges, xs)
    starts = np.searchsorted(lines, np.arange(len(xs) + 1))
    pairs = np.column_stack([ya, yb])
    return [pairs[starts[i] : starts[i + 1]] for i in range(len(xs))]


def line_positions(region: BaseGeometry, cut_width: float) -> np.ndarray:
    """x' of the swath lines: kW spacing, centred on the region so both outer strips end at its edges.

    The outermost strips reach exactly the region's extreme x' (no missing last swath), and no line lies
    outside it.
    """
    xmin, _, xmax, _ = region.bounds
    width = xmax - xmin
    m = max(1, int(np.ceil(width / cut_width - 1e-9)))
    if m == 1:
        return np.array([(xmin + xmax) / 2])
    first = xmin + cut_width / 2
    last = xmax - cut_width / 2
    return np.linspace(first, last, m) if last > first else np.array([(xmin + xmax) / 2])


def merge_intervals(iv: np.ndarray) -> np.ndarray:
    if len(iv) == 0:
        return iv
    iv = iv[np.argsort(iv[:, 0])]
    out = [iv[0].copy()]
    for a, b in iv[1:]:
        if a <= out[-1][1] + 1e-9:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append(np.array([a, b]))
    return np.array(out)


def need_intervals(edges: np.ndarray, xs: np.ndarray, cut_width: float) -> list[np.ndarray]:
    """What each strip [x - W/2, x + W/2] must cover: crossings of the centre and both strip edges, merged."""
    half = 0.499 * cut_width
    centre = line_intervals(edges, xs)
    left = line_intervals(edges, xs - half)
    right = line_intervals(edges, xs + half)
    return [merge_intervals(np.vstack(t)) for t in zip(centre, left, right, strict=True)]
