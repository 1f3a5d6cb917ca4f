"""A stored field in its local metric frame."""

from __future__ import annotations

from typing import Any

from shapely.geometry import MultiPolygon, Polygon, shape

from protocol.geo import LocalFrame


def frame_of(origin_lon: float, origin_lat: float) -> LocalFrame:
    return LocalFrame(origin_lon, origin_lat)


def to_local_geometry(geometry: dict[str, Any], frame: LocalFrame) -> Polygon | MultiPolygon:
    def ring(r):
        return frame.coords_to_local(r)

    if geometry["type"] == "Polygon":
        rings = [ring(r) for r in geometry["coordinates"]]
        return Polygon(rings[0], rings[1:])
    return MultiPolygon([Polygon(ring(p[0]), [ring(h) for h in p[1:]]) for p in geometry["coordinates"]])


def local_geojson(geom: Polygon | MultiPolygon) -> dict[str, Any]:
    from shapely.geometry import mapping

    m = mapping(geom)
    return {"type": m["type"], "coordinates": _lists(m["coordinates"])}


def _lists(obj):
    if isinstance(obj, tuple | list):
        if obj and isinstance(obj[0], float | int):
            return [float(v) for v in obj]
        return [_lists(o) for o in obj]
    return obj


def from_local_geojson(data: dict[str, Any]) -> Polygon | MultiPolygon:
    geom = shape(data)
    if not isinstance(geom, Polygon | MultiPolygon):
        raise ValueError(f"expected a Polygon or MultiPolygon, got {geom.geom_type}")
    return geom
