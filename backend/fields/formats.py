"""Field boundaries to and from files: GeoJSON, KML and recorded NMEA logs."""

from __future__ import annotations

import json
import math
from typing import Any
from xml.etree.ElementTree import Element, SubElement, tostring

import defusedxml.ElementTree as SafeET
import shapely
from pynmeagps import NMEAReader
from shapely.geometry import LineString, Polygon, mapping
from shapely.validation import explain_validity

from backend.fields.validation import GeometryError
from protocol.geo import LocalFrame

KML_NS = "http://www.opengis.net/kml/2.2"
# a recorded loop is closed when it ends this close to its start
LOOP_CLOSE_TOLERANCE_M = 5.0
BOUNDARY_SIMPLIFY_M = 0.03


# ---- GeoJSON ---------------------------------------------------------------------------------------------


def geometry_from_geojson(data: Any) -> dict[str, Any]:
    """The geometry of a GeoJSON Feature, FeatureCollection (first feature) or bare geometry."""
    if not isinstance(data, dict):
        raise GeometryError("GeoJSON must be an object")
    kind = data.get("type")
    if kind == "FeatureCollection":
        feats = data.get("features")
        if not isinstance(feats, list) or not feats:
            raise GeometryError("FeatureCollection has no features")
        data = feats[0]
        kind = data.get("type") if isinstance(data, dict) else None
    if kind == "Feature":
        geom = data.get("geometry")
        if not isinstance(geom, dict):
            raise GeometryError("Feature has no geometry")
        return geom
    return data


def parse_geojson_bytes(raw: bytes) -> dict[str, Any]:
    try:
        data = json.loads(raw.decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GeometryError(f"file is not valid GeoJSON: {exc}") from exc
    except RecursionError as exc:
        raise GeometryError("file is not valid GeoJSON: it is nested too deeply") from exc
    return geometry_from_geojson(data)


# ---- KML -------------------------------------------------------------------------------------------------


def _kml_ring(parent: Element, ring: list[list[float]]) -> None:
    lr = SubElement(parent, "LinearRing")
    SubElement(lr, "coordinates").text = " ".join(f"{p[0]:.9f},{p[1]:.9f}" for p in ring)


def _kml_polygon(parent: Element, rings: list[list[list[float]]]) -> None:
    poly = SubElement(parent, "Polygon")
    _kml_ring(SubElement(poly, "outerBoundaryIs"), rings[0])
    for hole in rings[1:]:
        _kml_ring(SubElement(poly, "innerBoundaryIs"), hole)


def to_kml(name: str, geometry: dict[str, Any]) -> str:
    kml = Element("kml", xmlns=KML_NS)
    doc = SubElement(kml, "Document")
    SubElement(doc, "name").text = name
    pm = SubElement(doc, "Placemark")
    SubElement(pm, "name").text = name
    if geometry["type"] == "Polygon":
        _kml_polygon(pm, geometry["coordinates"])
    else:
        multi = SubElement(pm, "MultiGeometry")
        for rings in geometry["coordinates"]:
            _kml_polygon(multi, rings)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(kml, encoding="unicode")


def _kml_coords(text: str | None, where: str) -> list[list[float]]:
    pts = []
    for tok in (text or "").split():
        parts = tok.split(",")
        try:
            lon, lat = float(parts[0]), float(parts[1])
        except (ValueError, IndexError) as exc:
            raise GeometryError(f"KML {where}: bad coordinate {tok[:40]!r}") from exc
        pts.append([lon, lat])
    return pts


def parse_kml_bytes(raw: bytes) -> dict[str, Any]:
    """The first Polygon (or all Polygons of the first Placemark) of a KML file, as GeoJSON."""
    try:
        root = SafeET.fromstring(raw)
    except Exception as exc:  # defusedxml raises its own errors for entity tricks
        raise GeometryError(f"file is not valid KML: {exc}") from exc

    def local(tag: str) -> str:
        return tag.rsplit("}", 1)[-1]

    placemark = next((e for e in root.iter() if local(e.tag) == "Placemark"), root)
    polygons = []
    for poly in (e for e in placemark.iter() if local(e.tag) == "Polygon"):
        outer, inner = None, []
        for child in poly:
            ring = next((e for e in child.iter() if local(e.tag) == "coordinates"), None)
            if local(child.tag) == "outerBoundaryIs":
                outer = _kml_coords(ring.text if ring is not None else "", "outer boundary")
            elif local(child.tag) == "innerBoundaryIs":
                inner.append(_kml_coords(ring.text if ring is not None else "", "inner boundary"))
        if outer is None:
            raise GeometryError("KML Polygon has no outerBoundaryIs")
        polygons.append([outer, *inner])
    if not polygons:
        raise GeometryError("KML file holds no Polygon")
    if len(polygons) == 1:
        return {"type": "Polygon", "coordinates": polygons[0]}
    return {"type": "MultiPolygon", "coordinates": polygons}


# ---- NMEA: a boundary recorded by driving it --------------------------------------------------------------


def rtk_fixes_from_nmea(raw: bytes) -> list[tuple[float, float]]:
    """(lon, lat) of every GGA sentence with RTK fixed quality (4), in order; other sentences are skipped."""
    fixes: list[tuple[float, float]] = []
    qualities: dict[int, int] = {}
    bad = 0
    for line in raw.splitlines():
        line = line.strip()
        if not line.startswith(b"$"):
            if line:
                bad += 1
            continue
        try:
            msg = NMEAReader.parse(line, validate=1)  # checksum validated
        except Exception:
            bad += 1
            continue
        if msg is None or getattr(msg, "msgID", "") != "GGA":
            continue
        q = int(getattr(msg, "quality", 0) or 0)
        qualities[q] = qualities.get(q, 0) + 1
        lat, lon = getattr(msg, "lat", ""), getattr(msg, "lon", "")
        if q != 4 or lat == "" or lon == "":
            continue
        lat, lon = float(lat), float(lon)
        if not (math.isfinite(lat) and math.isfinite(lon)):
            continue
        fixes.append((lon, lat))
    if not fixes:
        seen = ", ".join(f"quality {q}: {c}" for q, c in sorted(qualities.items())) or "no GGA sentences"
        extra = f"; {bad} lines were not valid NMEA" if bad else ""
        raise GeometryError(f"NMEA log has no RTK-fixed (quality 4) GGA positions ({seen}){extra}")
    return fixes


def _close_loop(xy: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The first loop: the track up to where it first comes back nearest its start after having gone round.

    A driver who overshoots the start point, or goes round a second time, does not make the boundary cross
    itself. "Gone round" is having come within 10 % of the track's greatest distance from the start; "back" is
    the nearest point of the first stretch that is then close to the start again (within
    LOOP_CLOSE_TOLERANCE_M, or half that greatest distance on a loop too small for it)."""
    d = [math.dist(xy[0], p) for p in xy]
    close = min(LOOP_CLOSE_TOLERANCE_M, 0.5 * max(d))
    away = next(i for i, di in enumerate(d) if di >= 0.9 * max(d))
    near = next((i for i in range(away, len(d)) if d[i] <= close), None)
    if near is None:  # it never came back: keep the nearest return, which boundary_from_track refuses
        back = min(range(away, len(d)), key=d.__getitem__)
        return xy[: back + 1]
    end = next((i for i in range(near, len(d)) if d[i] > close), len(d))
    back = min(range(near, end), key=d.__getitem__)
    return xy[: back + 1]


def _loop_crossing_near_start(ring: list[tuple[float, float]], frame: LocalFrame) -> Polygon:
    """A loop whose end crosses its beginning (the driver came round a little inside or outside the start):
    the boundary is the largest area it encloses. A crossing anywhere else is a track that crosses itself."""
    noded = shapely.union_all([LineString(ring)])  # split where the track crosses itself
    faces = list(shapely.get_parts(shapely.polygonize(shapely.get_parts(noded))))
    reason = explain_validity(Polygon(ring))
    where = reason.partition("[")[2].rstrip("]").split()
    if not faces or len(where) < 2:
        raise GeometryError(f"recorded track crosses itself ({reason.split('[')[0].strip().lower()})")
    cross = (float(where[0]), float(where[1]))
    if math.dist(cross, ring[0]) > LOOP_CLOSE_TOLERANCE_M:
        lon, lat = frame.to_wgs84(*cross)
        raise GeometryError(f"recorded track crosses itself at (lon {lon:.7f}, lat {lat:.7f})")
    return max(faces, key=lambda f: f.area)


def boundary_from_track(points_lonlat: list[tuple[float, float]]) -> dict[str, Any]:
    """A field boundary from a recorded loop of positions, simplified to a few centimetres.

    The loop must end near where it started (within LOOP_CLOSE_TOLERANCE_M) and must not cross itself.
    """
    if len(points_lonlat) < 3:
        raise GeometryError(f"recorded track has {len(points_lonlat)} RTK positions; a boundary needs more")
    lon0 = sum(p[0] for p in points_lonlat) / len(points_lonlat)
    lat0 = sum(p[1] for p in points_lonlat) / len(points_lonlat)
    frame = LocalFrame(lon0, lat0)
    xy = frame.coords_to_local(points_lonlat)
    xy = _close_loop(xy)
    if len(set(xy)) < 3:
        raise GeometryError(
            f"recorded track has {len(set(xy))} distinct RTK positions in its loop; a boundary needs a loop "
            "driven around the field"
        )
    gap = math.dist(xy[0], xy[-1])
    path = LineString(xy)
    if gap > LOOP_CLOSE_TOLERANCE_M:
        raise GeometryError(
            f"recorded track does not close: it ends {gap:.1f} m from where it started "
            f"(at most {LOOP_CLOSE_TOLERANCE_M:g} m); drive back to the start point"
        )
    simplified = path.simplify(BOUNDARY_SIMPLIFY_M, preserve_topology=False)
    ring = list(simplified.coords)
    if ring[0] != ring[-1]:
        ring.append(ring[0])
    if len(ring) < 4:
        raise GeometryError(
            f"recorded loop encloses no area (within {BOUNDARY_SIMPLIFY_M * 100:g} cm it is a line)"
        )
    poly = Polygon(ring)
    if not poly.is_valid:
        poly = _loop_crossing_near_start(ring, frame)
    poly = poly.normalize()
    return {"type": "Polygon", "coordinates": [frame.coords_to_wgs84(mapping(poly)["coordinates"][0])]}


def parse_nmea_bytes(raw: bytes) -> dict[str, Any]:
    return boundary_from_track(rtk_fixes_from_nmea(raw))


def parse_upload(raw: bytes, fmt: str) -> dict[str, Any]:
    fmt = fmt.lower()
    if fmt == "geojson":
        return parse_geojson_bytes(raw)
    if fmt == "kml":
        return parse_kml_bytes(raw)
    if fmt == "nmea":
        return parse_nmea_bytes(raw)
    raise GeometryError(f"format must be geojson, kml or nmea, got {fmt[:20]!r}")
