"""Field boundaries to and from files by hand: GeoJSON in, KML out, and recorded tracks (NMEA logs) made into
boundaries. The GIS formats (KML, Shapefile, GeoPackage, GPX) are read through GDAL in ``gis``."""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any
from xml.etree.ElementTree import Element, SubElement, tostring

import shapely
from pynmeagps import NMEAReader
from shapely.geometry import LineString, Polygon, mapping
from shapely.validation import explain_validity

from backend.fields.features import MAX_FEATURES, FileFeature, name_from_properties
from backend.fields.validation import GeometryError
from protocol.geo import LocalFrame

KML_NS = "http://www.opengis.net/kml/2.2"
# a recorded loop is closed when it ends this close to its start
LOOP_CLOSE_TOLERANCE_M = 5.0
BOUNDARY_SIMPLIFY_M = 0.03
Point2 = tuple[float, float]


# ---- GeoJSON ---------------------------------------------------------------------------------------------


def _geojson_feature(data: Any, where: str) -> FileFeature | None:
    """A GeoJSON Feature or bare geometry as a file feature; None for points and lines."""
    if not isinstance(data, dict):
        raise GeometryError(f"{where} must be an object")
    props = data.get("properties") if data.get("type") == "Feature" else None
    geom = data.get("geometry") if data.get("type") == "Feature" else data
    if not isinstance(geom, dict):
        raise GeometryError(f"{where} has no geometry")
    if geom.get("type") in ("Point", "MultiPoint", "LineString", "MultiLineString"):
        return None
    name = name_from_properties(props) if isinstance(props, dict) else None
    return FileFeature(name=name, geometry=geom)


def geojson_features(data: Any) -> list[FileFeature]:
    """The polygons of a GeoJSON FeatureCollection, Feature or bare geometry (points and lines left out)."""
    if isinstance(data, dict) and data.get("type") == "FeatureCollection":
        feats = data.get("features")
        if not isinstance(feats, list) or not feats:
            raise GeometryError("FeatureCollection has no features")
        if len(feats) > MAX_FEATURES:
            raise GeometryError(f"it has {len(feats)} features; at most {MAX_FEATURES} are")
        found = [_geojson_feature(f, f"feature {k}") for k, f in enumerate(feats)]
    else:
        found = [_geojson_feature(data, "GeoJSON")]
    return [f for f in found if f is not None]


def parse_geojson_bytes(raw: bytes) -> list[FileFeature]:
    try:
        data = json.loads(raw.decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GeometryError(f"file is not valid GeoJSON: {exc}") from exc
    except RecursionError as exc:
        raise GeometryError("file is not valid GeoJSON: it is nested too deeply") from exc
    return geojson_features(data)


# ---- KML -------------------------------------------------------------------------------------------------


def _kml_coords(parent: Element, points: list[list[float]]) -> None:
    SubElement(parent, "coordinates").text = " ".join(f"{p[0]:.9f},{p[1]:.9f}" for p in points)


def _kml_ring(parent: Element, ring: list[list[float]]) -> None:
    _kml_coords(SubElement(parent, "LinearRing"), ring)


def _kml_polygon(parent: Element, rings: list[list[list[float]]]) -> None:
    poly = SubElement(parent, "Polygon")
    _kml_ring(SubElement(poly, "outerBoundaryIs"), rings[0])
    for hole in rings[1:]:
        _kml_ring(SubElement(poly, "innerBoundaryIs"), hole)


def _kml_geometry(parent: Element, geometry: Mapping[str, Any]) -> None:
    kind, coords = geometry["type"], geometry["coordinates"]
    if kind == "Polygon":
        _kml_polygon(parent, coords)
    elif kind == "LineString":
        _kml_coords(SubElement(parent, "LineString"), coords)
    elif kind in ("MultiPolygon", "MultiLineString"):
        multi = SubElement(parent, "MultiGeometry")
        for part in coords:
            _kml_geometry(multi, {"type": kind[len("Multi") :], "coordinates": part})
    else:
        raise ValueError(f"no KML for a {kind}")


def placemarks_kml(name: str, placemarks: Sequence[tuple[str, Mapping[str, Any]]]) -> str:
    """A KML document of named placemarks, each a (Multi)Polygon or (Multi)LineString in WGS84."""
    kml = Element("kml", xmlns=KML_NS)
    doc = SubElement(kml, "Document")
    SubElement(doc, "name").text = name
    for pm_name, geometry in placemarks:
        pm = SubElement(doc, "Placemark")
        SubElement(pm, "name").text = pm_name
        _kml_geometry(pm, geometry)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(kml, encoding="unicode")


def to_kml(name: str, geometry: dict[str, Any]) -> str:
    return placemarks_kml(name, [(name, geometry)])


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


def _close_loop(xy: list[tuple[float, float]], tolerance: float) -> list[tuple[float, float]]:
    """The first loop: the track up to where it first comes back nearest its start after having gone round.

    A driver who overshoots the start point, or goes round a second time, does not make the boundary cross
    itself. "Gone round" is having come within 10 % of the track's greatest distance from the start; "back" is
    the nearest point of the first stretch that is then close to the start again (within the closing
    tolerance, or half that greatest distance on a loop too small for it)."""
    d = [math.dist(xy[0], p) for p in xy]
    close = min(tolerance, 0.5 * max(d))
    away = next(i for i, di in enumerate(d) if di >= 0.9 * max(d))
    near = next((i for i in range(away, len(d)) if d[i] <= close), None)
    if near is None:  # it never came back: keep the nearest return, which boundary_from_track refuses
        back = min(range(away, len(d)), key=d.__getitem__)
        return xy[: back + 1]
    end = next((i for i in range(near, len(d)) if d[i] > close), len(d))
    back = min(range(near, end), key=d.__getitem__)
    return xy[: back + 1]


def _closing_tolerance(xy: list[tuple[float, float]]) -> float:
    """How near its start a loop must end: LOOP_CLOSE_TOLERANCE_M, or two sample steps of a track logged
    sparsely (a hand-held receiver logging every 10 m cannot come back closer than that)."""
    steps = sorted(math.dist(a, b) for a, b in itertools.pairwise(xy))
    return max(LOOP_CLOSE_TOLERANCE_M, 2.0 * steps[len(steps) // 2]) if steps else LOOP_CLOSE_TOLERANCE_M


def _thinned(xy: list[Point2]) -> list[Point2]:
    """The track without the jitter of a mower standing still (a centimetre or two of GNSS noise, which
    zig-zags across itself): a position is kept once it is 2 x BOUNDARY_SIMPLIFY_M from the last kept."""
    if not xy:
        return xy
    kept = [xy[0]]
    for p in xy[1:]:
        if math.dist(p, kept[-1]) >= 2 * BOUNDARY_SIMPLIFY_M:
            kept.append(p)
    return kept


def _loop_crossing_near_start(ring: list[Point2], frame: LocalFrame, tolerance: float) -> Polygon:
    """A loop whose end crosses its beginning (the driver came round a little inside or outside the start):
    the boundary is the largest area it encloses. A crossing anywhere else is a track that crosses itself."""
    noded = shapely.union_all([LineString(ring)])  # split where the track crosses itself
    faces = list(shapely.get_parts(shapely.polygonize(shapely.get_parts(noded))))
    reason = explain_validity(Polygon(ring))
    where = reason.partition("[")[2].rstrip("]").split()
    if not faces or len(where) < 2:
        raise GeometryError(f"recorded track crosses itself ({reason.split('[')[0].strip().lower()})")
    cross = (float(where[0]), float(where[1]))
    if math.dist(cross, ring[0]) > tolerance:
        lon, lat = frame.to_wgs84(*cross)
        raise GeometryError(f"recorded track crosses itself at (lon {lon:.7f}, lat {lat:.7f})")
    return max(faces, key=lambda f: f.area)


def boundary_from_track(points_lonlat: list[tuple[float, float]]) -> dict[str, Any]:
    """A field boundary from a recorded loop of positions, simplified to a few centimetres.

    The loop must end near where it started (within LOOP_CLOSE_TOLERANCE_M, or two sample steps of a sparse
    track) and must not cross itself.
    """
    if len(points_lonlat) < 3:
        raise GeometryError(f"recorded track has {len(points_lonlat)} positions; a boundary needs more")
    lon0 = sum(p[0] for p in points_lonlat) / len(points_lonlat)
    lat0 = sum(p[1] for p in points_lonlat) / len(points_lonlat)
    frame = LocalFrame(lon0, lat0)
    xy = _thinned(frame.coords_to_local(points_lonlat))
    tolerance = _closing_tolerance(xy)
    xy = _close_loop(xy, tolerance)
    if len(set(xy)) < 3:
        raise GeometryError(
            f"recorded track has {len(set(xy))} distinct positions in its loop; a boundary needs a loop "
            "driven around the field"
        )
    gap = math.dist(xy[0], xy[-1])
    path = LineString(xy)
    if gap > tolerance:
        raise GeometryError(
            f"recorded track does not close: it ends {gap:.1f} m from where it started "
            f"(at most {tolerance:.3g} m); drive back to the start point"
        )
    simplified = path.simplify(BOUNDARY_SIMPLIFY_M, preserve_topology=False)
    ring: list[Point2] = [(c[0], c[1]) for c in simplified.coords]
    if ring[0] != ring[-1]:
        ring.append(ring[0])
    if len(ring) < 4:
        raise GeometryError(
            f"recorded loop encloses no area (within {BOUNDARY_SIMPLIFY_M * 100:g} cm it is a line)"
        )
    poly = Polygon(ring)
    if not poly.is_valid:
        poly = _loop_crossing_near_start(ring, frame, tolerance)
    outline = mapping(poly.normalize())["coordinates"][0]
    return {"type": "Polygon", "coordinates": [frame.coords_to_wgs84(outline)]}


def parse_nmea_bytes(raw: bytes) -> list[FileFeature]:
    return [FileFeature(name=None, geometry=boundary_from_track(rtk_fixes_from_nmea(raw)), source="track")]
