"""Validation of field geometry given by users, with messages that say what is wrong and where.

A field is a GeoJSON (RFC 7946) Polygon or MultiPolygon in WGS84 lon/lat. Its first ring is the boundary,
further rings are exclusion zones (holes). Checks run from the cheapest to the dearest, and each failure
raises :class:`GeometryError` with one sentence a user can act on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.validation import explain_validity

from protocol.geo import LocalFrame, geodesic_polygon_area_m2

MIN_AREA_M2 = 1.0
MAX_AREA_M2 = 100e6  # 100 km2
MAX_VERTICES = 100_000


class GeometryError(ValueError):
    """A field geometry that cannot be accepted; the message says why and where."""


@dataclass(frozen=True)
class ValidField:
    geometry: dict[str, Any]  # normalised GeoJSON (2D positions, closed rings)
    frame: LocalFrame
    local: Polygon | MultiPolygon  # the same field in local metres
    area_m2: float  # geodesic


def _fmt(lon: float, lat: float) -> str:
    return f"(lon {lon:.7f}, lat {lat:.7f})"


def _position(p: Any, where: str) -> tuple[float, float]:
    if not isinstance(p, list | tuple) or len(p) < 2:
        raise GeometryError(f"{where}: a position must be [longitude, latitude], got {str(p)[:60]}")
    if len(p) > 3:
        raise GeometryError(f"{where}: a position has 2 or 3 numbers, got {len(p)}")
    vals = []
    for v in p[:2]:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise GeometryError(f"{where}: coordinates must be numbers, got {v!r}"[:200])
        if not math.isfinite(v):
            raise GeometryError(f"{where}: coordinate is {v} (NaN or infinity is not a position)")
        vals.append(float(v))
    lon, lat = vals
    if not -180.0 <= lon <= 180.0:
        raise GeometryError(f"{where}: longitude {lon} is out of range [-180, 180] (is it lon/lat order?)")
    if not -90.0 <= lat <= 90.0:
        raise GeometryError(f"{where}: latitude {lat} is out of range [-90, 90] (is it lon/lat order?)")
    return lon, lat


def _ring(raw: Any, where: str) -> list[tuple[float, float]]:
    if not isinstance(raw, list):
        raise GeometryError(f"{where}: a ring must be a list of positions")
    pts = [_position(p, f"{where}, position {i}") for i, p in enumerate(raw)]
    distinct = set(pts)
    if len(distinct) < 3:
        raise GeometryError(f"{where}: needs at least 3 distinct points, has {len(distinct)}")
    if pts[0] != pts[-1]:
        raise GeometryError(
            f"{where}: ring is not closed: first position {_fmt(*pts[0])} differs from last {_fmt(*pts[-1])}"
        )
    if len(pts) < 4:
        raise GeometryError(f"{where}: a closed ring needs at least 4 positions, has {len(pts)}")
    return pts


def _rings_of_polygon(coords: Any, where: str) -> list[list[tuple[float, float]]]:
    if not isinstance(coords, list) or not coords:
        raise GeometryError(f"{where}: coordinates must be a non-empty list of rings")
    names = ["boundary"] + [f"exclusion zone {k}" for k in range(1, len(coords))]
    return [_ring(r, f"{where} {names[k]}") for k, r in enumerate(coords)]


def _check_polygon(rings_xy: list[list[tuple[float, float]]], frame: LocalFrame, where: str) -> Polygon:
    shell_xy = rings_xy[0]
    shell = Polygon(shell_xy)
    if not shell.is_valid:
        raise GeometryError(f"{where} boundary: {_explain(shell, frame)}")
    holes: list[Polygon] = []
    for k, hole_xy in enumerate(rings_xy[1:], start=1):
        hole = Polygon(hole_xy)
        if not hole.is_valid:
            raise GeometryError(f"{where} exclusion zone {k}: {_explain(hole, frame)}")
        if hole.exterior.distance(shell.exterior) < 1e-3:
            near = shapely.shortest_line(hole.exterior, shell.exterior).coords[0]
            raise GeometryError(
                f"{where} exclusion zone {k} crosses or touches the field boundary near "
                f"{_fmt(*frame.to_wgs84(*near))}"
            )
        if not shell.contains(hole):
            raise GeometryError(f"{where} exclusion zone {k} lies outside the field boundary")
        for j, other in enumerate(holes, start=1):
            if hole.intersects(other):
                p = hole.intersection(other).representative_point()
                raise GeometryError(
                    f"{where} exclusion zones {j} and {k} overlap or touch at "
                    f"{_fmt(*frame.to_wgs84(p.x, p.y))}"
                )
        holes.append(hole)
    poly = Polygon(shell_xy, rings_xy[1:])
    if not poly.is_valid:
        raise GeometryError(f"{where}: {_explain(poly, frame)}")
    return poly


def _explain(geom, frame: LocalFrame) -> str:
    """shapely's reason, with the location turned back into lon/lat."""
    reason = explain_validity(geom)
    text, _, loc = reason.partition("[")
    text = text.strip().lower()
    if text.startswith("self-intersection") or text.startswith("ring self-intersection"):
        text = "the ring crosses itself"
    elif text.startswith("too few points"):
        text = "too few distinct points"
    if loc:
        try:
            x, y = (float(v) for v in loc.rstrip("]").split()[:2])
            return f"{text} at {_fmt(*frame.to_wgs84(x, y))}"
        except ValueError:
            pass
    return text


def _polygons_of(geometry: Any) -> tuple[str, list[list[list[tuple[float, float]]]]]:
    """The geometry's type and its polygons' rings of (lon, lat), each ring checked on its own."""
    if not isinstance(geometry, dict):
        raise GeometryError("geometry must be a GeoJSON object with 'type' and 'coordinates'")
    gtype = geometry.get("type")
    if gtype in ("Feature", "FeatureCollection"):
        raise GeometryError(f"geometry must be a Polygon or MultiPolygon geometry, not a {gtype}")
    if gtype not in ("Polygon", "MultiPolygon"):
        raise GeometryError(f"geometry type must be Polygon or MultiPolygon, got {str(gtype)[:40]!r}")
    coords = geometry.get("coordinates")
    if gtype == "Polygon":
        return gtype, [_rings_of_polygon(coords, "polygon")]
    if not isinstance(coords, list) or not coords:
        raise GeometryError("MultiPolygon coordinates must be a non-empty list of polygons")
    return gtype, [_rings_of_polygon(c, f"polygon {i + 1}") for i, c in enumerate(coords)]


def _check_apart(local_polys: list[Polygon], frame: LocalFrame) -> None:
    """The parts of a field neither overlap nor touch."""
    for i in range(len(local_polys)):
        for j in range(i + 1, len(local_polys)):
            if local_polys[i].intersects(local_polys[j]):
                p = local_polys[i].intersection(local_polys[j]).representative_point()
                raise GeometryError(
                    f"polygons {i + 1} and {j + 1} overlap or touch at {_fmt(*frame.to_wgs84(p.x, p.y))}"
                )


def _checked_area(polys_ll: list[list[list[tuple[float, float]]]]) -> float:
    """The field's geodesic area in m2, refused outside MIN_AREA_M2..MAX_AREA_M2."""
    area = 0.0
    for rings in polys_ll:
        area += geodesic_polygon_area_m2(rings)
    if area < MIN_AREA_M2:
        raise GeometryError(f"field area is {area:.3g} m2; at least {MIN_AREA_M2:g} m2 is needed")
    if area > MAX_AREA_M2:
        raise GeometryError(
            f"field area is {area / 1e6:.1f} km2; at most {MAX_AREA_M2 / 1e6:g} km2 is accepted"
        )
    return area


def validate_field_geometry(geometry: Any) -> ValidField:
    """Check a GeoJSON geometry and return it normalised, with its local frame and geodesic area."""
    gtype, polys_ll = _polygons_of(geometry)

    n_vertices = sum(len(r) for rings in polys_ll for r in rings)
    if n_vertices > MAX_VERTICES:
        raise GeometryError(f"field has {n_vertices} vertices; at most {MAX_VERTICES} are accepted")
    lons = [p[0] for rings in polys_ll for p in rings[0]]
    if max(lons) - min(lons) > 180.0:
        raise GeometryError("field spans more than 180 degrees of longitude (crossing the antimeridian?)")

    # local frame: centre of the bounding box of all boundaries
    lats = [p[1] for rings in polys_ll for p in rings[0]]
    frame = LocalFrame((min(lons) + max(lons)) / 2.0, (min(lats) + max(lats)) / 2.0)

    label = "polygon" if gtype == "Polygon" else "polygon {}"
    local_polys = []
    for i, rings in enumerate(polys_ll):
        rings_xy = [frame.coords_to_local(r) for r in rings]
        local_polys.append(_check_polygon(rings_xy, frame, label.format(i + 1)))
    _check_apart(local_polys, frame)
    area = _checked_area(polys_ll)

    local: Polygon | MultiPolygon = local_polys[0] if gtype == "Polygon" else MultiPolygon(local_polys)

    norm_polys = [[[list(p) for p in r] for r in rings] for rings in polys_ll]
    normalised = (
        {"type": "Polygon", "coordinates": norm_polys[0]}
        if gtype == "Polygon"
        else {"type": "MultiPolygon", "coordinates": norm_polys}
    )
    return ValidField(geometry=normalised, frame=frame, local=local, area_m2=area)
