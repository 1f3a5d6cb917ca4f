"""Geodesy in one place: WGS84 lon/lat outside, a local metric frame inside.

The local frame of a field is a transverse Mercator projection centred on the field's origin (its
``lon0, lat0``), with x pointing east and y pointing north, in metres. Over a field of a few kilometres its
scale error is below 1e-7, so distances and areas measured in it are those on the ground; both the backend
(planning, coverage) and the onboard agent (tracking) use this same frame, so a plan computed on one side is
driven on the other without any conversion drift.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pyproj import Geod, Transformer

_GEOD = Geod(ellps="WGS84")


@dataclass(frozen=True)
class LocalFrame:
    """A local east-north metric frame centred on ``(lon0, lat0)`` (degrees, WGS84)."""

    lon0: float
    lat0: float
    _fwd: Transformer = field(init=False, repr=False, compare=False)
    _inv: Transformer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lon0) and math.isfinite(self.lat0)):
            raise ValueError("frame origin must be finite")
        if not (-180.0 <= self.lon0 <= 180.0 and -90.0 <= self.lat0 <= 90.0):
            raise ValueError(f"frame origin out of range: lon={self.lon0}, lat={self.lat0}")
        # The same pipeline pyproj builds from EPSG:4326 to this tmerc (degrees to radians, then the
        # projection on the WGS84 ellipsoid), given directly: from_crs would spend ~100 ms searching the
        # PROJ database for it on every new frame.
        tmerc = f"+proj=tmerc +lat_0={self.lat0!r} +lon_0={self.lon0!r} +k=1 +x_0=0 +y_0=0 +ellps=WGS84"
        fwd = f"+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad +step {tmerc}"
        inv = f"+proj=pipeline +step +inv {tmerc} +step +proj=unitconvert +xy_in=rad +xy_out=deg"
        object.__setattr__(self, "_fwd", Transformer.from_pipeline(fwd))
        object.__setattr__(self, "_inv", Transformer.from_pipeline(inv))

    def to_local(self, lon: float | np.ndarray, lat: float | np.ndarray) -> tuple[Any, Any]:
        """WGS84 degrees to local metres (x east, y north): floats for floats, arrays for arrays."""
        x, y = self._fwd.transform(lon, lat)
        return x, y

    def to_wgs84(self, x: float | np.ndarray, y: float | np.ndarray) -> tuple[Any, Any]:
        """Local metres to WGS84 degrees (lon, lat): floats for floats, arrays for arrays."""
        lon, lat = self._inv.transform(x, y)
        return lon, lat

    def coords_to_local(self, coords: Sequence[Sequence[float]] | np.ndarray) -> list[tuple[float, float]]:
        arr = np.asarray(coords, dtype=float)
        if arr.size == 0:
            return []
        x, y = self.to_local(arr[:, 0], arr[:, 1])
        return list(zip(np.asarray(x).tolist(), np.asarray(y).tolist(), strict=True))

    def coords_to_wgs84(self, coords: Sequence[Sequence[float]] | np.ndarray) -> list[tuple[float, float]]:
        arr = np.asarray(coords, dtype=float)
        if arr.size == 0:
            return []
        lon, lat = self.to_wgs84(arr[:, 0], arr[:, 1])
        return list(zip(np.asarray(lon).tolist(), np.asarray(lat).tolist(), strict=True))


def geodesic_ring_area_m2(ring: Iterable[Sequence[float]]) -> float:
    """Unsigned geodesic area (m2) of a lon/lat ring on the WGS84 ellipsoid."""
    pts = list(ring)
    lons = [p[0] for p in pts]
    lats = [p[1] for p in pts]
    area, _ = _GEOD.polygon_area_perimeter(lons, lats)
    return abs(area)


def geodesic_polygon_area_m2(rings: Sequence[Sequence[Sequence[float]]]) -> float:
    """Geodesic area of a GeoJSON polygon's rings: the shell less its holes."""
    if not rings:
        return 0.0
    total = geodesic_ring_area_m2(rings[0])
    for hole in rings[1:]:
        total -= geodesic_ring_area_m2(hole)
    return total


def geodesic_distance_m(lon1: float, lat1: float, lon2: float, lat2: float) -> float:
    _, _, dist = _GEOD.inv(lon1, lat1, lon2, lat2)
    return float(dist)
