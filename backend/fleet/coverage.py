"""Live coverage of a mission: the swept cutter footprint on a raster over the field.

Each telemetry sample stamps the strip the cutter swept since the previous sample (a rectangle of the
cutting width W, with round joins) into a boolean grid and counts the newly covered field cells, so the
cost of a sample depends only on the distance moved, never on the mission's length. The covered fraction
is covered field cells over field cells.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

MAX_CELLS = 20_000_000
MAX_JUMP_M = 5.0  # a longer step between samples is a gap, not a swept strip


def rasterize(
    field: Polygon | MultiPolygon, x0: float, y0: float, cell: float, nx: int, ny: int
) -> np.ndarray:
    """Boolean mask of the cells whose centres lie inside the field, row by row (scanlines)."""
    mask = np.zeros((ny, nx), dtype=bool)
    ys = y0 + (np.arange(ny) + 0.5) * cell
    minx, _, maxx, _ = field.bounds
    lines = shapely.linestrings(
        np.stack([np.full(ny, minx - 1), ys, np.full(ny, maxx + 1), ys], axis=1).reshape(ny, 2, 2)
    )
    cuts = np.asarray(shapely.intersection(lines, field))  # one piece per scanline
    for row, cut in enumerate(cuts):
        if cut.is_empty:
            continue
        parts = getattr(cut, "geoms", [cut])
        for part in parts:
            if part.geom_type != "LineString":
                continue
            xa, xb = sorted((part.coords[0][0], part.coords[-1][0]))
            i0 = max(0, math.ceil((xa - x0) / cell - 0.5))
            i1 = min(nx - 1, math.floor((xb - x0) / cell - 0.5))
            if i1 >= i0:
                mask[row, i0 : i1 + 1] = True
    return mask


class CoverageGrid:
    def __init__(
        self, field: Polygon | MultiPolygon, cut_width_m: float, cell_m: float | None = None
    ) -> None:
        if cut_width_m <= 0:
            raise ValueError("cutting width must be positive")
        self.width = cut_width_m
        minx, miny, maxx, maxy = field.bounds
        area_box = (maxx - minx + 2 * cut_width_m) * (maxy - miny + 2 * cut_width_m)
        cell = cell_m or cut_width_m / 10.0
        cell = max(cell, math.sqrt(area_box / MAX_CELLS))
        self.cell = cell
        self.x0, self.y0 = minx - cut_width_m, miny - cut_width_m
        self.nx = math.ceil((maxx - minx + 2 * cut_width_m) / cell)
        self.ny = math.ceil((maxy - miny + 2 * cut_width_m) / cell)
        self.field_mask = rasterize(field, self.x0, self.y0, cell, self.nx, self.ny)
        self.field_cells = int(self.field_mask.sum())
        self.covered = np.zeros_like(self.field_mask)
        self.covered_cells = 0
        self._last: tuple[float, float] | None = None

    @property
    def fraction(self) -> float:
        return self.covered_cells / self.field_cells if self.field_cells else 0.0

    def lift(self) -> None:
        """The cutter stopped cutting: the next sample starts a new strip."""
        self._last = None

    def add(self, x: float, y: float) -> None:
        """The cutter centre is at (x, y) and cutting: stamp the strip swept since the last sample."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return
        last = self._last if self._last is not None else (x, y)
        if math.dist(last, (x, y)) > MAX_JUMP_M:
            last = (x, y)
        self._stamp(last, (x, y))
        self._last = (x, y)

    def _stamp(self, a: tuple[float, float], b: tuple[float, float]) -> None:
        r = self.width / 2.0
        c = self.cell
        i0 = max(0, int((min(a[0], b[0]) - r - self.x0) / c))
        i1 = min(self.nx, int((max(a[0], b[0]) + r - self.x0) / c) + 2)
        j0 = max(0, int((min(a[1], b[1]) - r - self.y0) / c))
        j1 = min(self.ny, int((max(a[1], b[1]) + r - self.y0) / c) + 2)
        if i1 <= i0 or j1 <= j0:
            return
        xs = self.x0 + (np.arange(i0, i1) + 0.5) * c
        ys = self.y0 + (np.arange(j0, j1) + 0.5) * c
        px = xs[None, :] - a[0]
        py = ys[:, None] - a[1]
        dx, dy = b[0] - a[0], b[1] - a[1]
        length2 = dx * dx + dy * dy
        ex: np.ndarray
        ey: np.ndarray
        if length2 > 1e-12:
            t = np.clip((px * dx + py * dy) / length2, 0.0, 1.0)
            ex, ey = px - t * dx, py - t * dy
        else:
            ex, ey = px, py
        hit = ex * ex + ey * ey <= r * r
        window = self.covered[j0:j1, i0:i1]
        new = hit & ~window & self.field_mask[j0:j1, i0:i1]
        self.covered_cells += int(new.sum())
        window |= hit


def footprint(points_xy: list[tuple[float, float]], cutting: list[bool], width: float) -> BaseGeometry:
    """The mowed area as a polygon: each cutting run of the track buffered by W/2."""
    runs: list[list[tuple[float, float]]] = []
    current: list[tuple[float, float]] = []
    prev = None
    for p, cut in zip(points_xy, cutting, strict=True):
        if cut and (prev is None or math.dist(prev, p) <= MAX_JUMP_M):
            current.append(p)
        else:
            if len(current) >= 1:
                runs.append(current)
            current = [p] if cut else []
        prev = p
    if current:
        runs.append(current)
    if not runs:
        return Polygon()
    geoms = [
        LineString(run).buffer(width / 2.0, quad_segs=4)
        if len(run) > 1
        else shapely.Point(run[0]).buffer(width / 2)
        for run in runs
    ]
    return shapely.union_all(geoms)
