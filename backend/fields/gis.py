"""Boundary files read through GDAL (pyogrio): KML, KMZ, zipped Shapefiles, GeoPackages and GPX tracks.

Every layer of the file is read; polygons (and the polygon parts of mixed geometry collections) become
features, points and lines are left out; a GPX track becomes a boundary the way a recorded NMEA log does.
Coordinates are reprojected to WGS84 from the file's own CRS (a Shapefile's .prj, a GeoPackage's SRS).
"""

from __future__ import annotations

import json
import os
import posixpath
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import Any

# GDAL's LIBKML driver would take KML files before the KML driver, and it reads ground overlays as polygons
# and follows links; the plain KML driver reads Placemarks only. A VRT file names other files to read. This
# must be set before GDAL registers its drivers; every file is also checked to be what its format says
# before GDAL opens it (_check_content), so a file in disguise is refused even if the drivers are there.
os.environ["GDAL_SKIP"] = " ".join(filter(None, [os.environ.get("GDAL_SKIP", ""), "LIBKML", "OGR_VRT"]))

import defusedxml.ElementTree as SafeET
import numpy as np
import pyogrio
import shapely
from pyogrio import raw as ogr_raw
from pyogrio.errors import DataLayerError, DataSourceError
from pyogrio.errors import GeometryError as OgrGeometryError
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError

from backend.fields.features import MAX_FEATURES, FileFeature, name_from_properties
from backend.fields.formats import boundary_from_track
from backend.fields.validation import GeometryError

# the GDAL driver each format must be read by: a file is never handed to a driver it was not meant for
DRIVERS = {"kml": "KML", "kmz": "KML", "shapefile": "ESRI Shapefile", "gpkg": "GPKG", "gpx": "GPX"}
# a zip (Shapefile, KMZ) may unpack to at most this much: no zip bombs
MAX_UNZIPPED_BYTES = 200 * 1024 * 1024
WGS84 = CRS.from_epsg(4326)

# GDAL's warnings about a file (an unclosed ring, a bad GeoPackage header): what matters is in the answer
warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"pyogrio\.")
pyogrio.set_gdal_config_options({"OGR_GEOMETRY_ACCEPT_UNCLOSED_RING": "NO", "GDAL_HTTP_TIMEOUT": "1"})


# the compression methods Python's zipfile reads (an encrypted member still fails, with its own message)
ZIP_METHODS = frozenset({zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED, zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA})


def _unzip(raw: bytes, folder: Path, suffix: str, what: str) -> list[Path]:
    """Unpack a zip into ``folder`` (one sub-folder per folder of the archive, so nothing escapes it) and
    return the members whose names end in ``suffix``."""
    try:
        zf = zipfile.ZipFile(_write(folder / "upload.zip", raw))
    except zipfile.BadZipFile as exc:
        raise GeometryError(f"file is not a valid zip archive ({exc})") from exc
    with zf:
        members = [m for m in zf.infolist() if not m.is_dir()]
        odd = next((m for m in members if m.compress_type not in ZIP_METHODS), None)
        if odd is not None:
            raise GeometryError(
                f"cannot unpack {odd.filename[:80]!r} from the zip: compression method {odd.compress_type} "
                "(stored, deflate, bzip2 and lzma are read)"
            )
        if sum(m.file_size for m in members) > MAX_UNZIPPED_BYTES:
            raise GeometryError(f"zip archive unpacks to more than {MAX_UNZIPPED_BYTES // 2**20} MB")
        dirs: dict[str, Path] = {}
        found = []
        for m in members:
            parent, base = posixpath.split(m.filename)
            if not base or base.startswith("."):  # also macOS's ._ resource files
                continue
            dest = dirs.setdefault(parent, folder / f"d{len(dirs)}") / base
            dest.parent.mkdir(exist_ok=True)
            try:
                dest.write_bytes(zf.read(m))
            except (zipfile.BadZipFile, RuntimeError, OSError) as exc:
                raise GeometryError(f"cannot unpack {m.filename[:80]!r} from the zip ({exc})") from exc
            if base.lower().endswith(suffix):
                found.append(dest)
    if not found:
        names = ", ".join(m.filename for m in members[:8]) or "nothing"
        raise GeometryError(f"zip archive holds no {what} (it holds {names[:300]})")
    return sorted(found)


def _write(path: Path, raw: bytes) -> Path:
    path.write_bytes(raw)
    return path


SHAPEFILE_CODE = b"\x00\x00\x27\x0a"  # a .shp starts with the file code 9994, big-endian
SQLITE_HEADER = b"SQLite format 3\x00"


def _xml_root(raw: bytes) -> str:
    try:
        root = SafeET.fromstring(raw)  # entity tricks and malformed XML are refused here
    except Exception as exc:  # defusedxml raises its own errors for entity tricks
        raise GeometryError(f"file is not valid XML: {exc}") from exc
    return str(root.tag).rsplit("}", 1)[-1]


def _check_content(path: Path, fmt: str) -> Path:
    """The file is what its format says, before GDAL (which would take any format it knows) opens it."""
    head = path.read_bytes()
    if fmt in ("kml", "kmz", "gpx"):
        want = "gpx" if fmt == "gpx" else "kml"
        root = _xml_root(head)
        if root.lower() != want:
            raise GeometryError(f"{path.name} is not {want.upper()}: its root element is <{root[:40]}>")
    elif fmt == "shapefile" and not head.startswith(SHAPEFILE_CODE):
        raise GeometryError(f"{path.name} is not a Shapefile .shp (it lacks the file code 9994)")
    elif fmt == "gpkg" and not head.startswith(SQLITE_HEADER):
        raise GeometryError("file is not a GeoPackage: it is not an SQLite database")
    return path


def _sources(raw: bytes, fmt: str, folder: Path) -> list[Path]:
    if fmt == "shapefile":
        found = _unzip(raw, folder, ".shp", "Shapefile (.shp)")
    elif fmt == "kmz":
        found = _unzip(raw, folder, ".kml", "KML document")
    else:
        found = [_write(folder / f"upload.{fmt}", raw)]
    return [_check_content(p, fmt) for p in found]


def _transformer(crs: str | None, geoms: np.ndarray, where: str) -> Transformer | None:
    if crs is None:
        lo, hi = shapely.total_bounds(geoms)[:2], shapely.total_bounds(geoms)[2:]
        if np.all(np.isfinite(lo)) and lo[0] >= -180 and hi[0] <= 180 and lo[1] >= -90 and hi[1] <= 90:
            return None  # no CRS given, and the numbers are longitudes and latitudes
        raise GeometryError(
            f"{where} has no coordinate reference system (a Shapefile needs its .prj) and its coordinates "
            "are not longitude/latitude"
        )
    try:
        source = CRS.from_user_input(crs)
    except CRSError as exc:
        raise GeometryError(f"{where}: unknown coordinate reference system {crs[:80]!r}") from exc
    if source.equals(WGS84, ignore_axis_order=True):
        return None
    return Transformer.from_crs(source, WGS84, always_xy=True)


def _to_wgs84(geoms: np.ndarray, transformer: Transformer | None, where: str) -> np.ndarray:
    geoms = shapely.force_2d(geoms)
    if transformer is None:
        return geoms

    def project(xy: np.ndarray) -> np.ndarray:
        lon, lat = transformer.transform(xy[:, 0], xy[:, 1])
        return np.column_stack([lon, lat])

    out = shapely.transform(geoms, project)
    coords = shapely.get_coordinates(out)
    if not np.all(np.isfinite(coords)):
        raise GeometryError(f"{where}: some coordinates lie outside the area of the file's coordinate system")
    return out


def _polygon_part(geom: Any) -> Any:
    """A Polygon or MultiPolygon as it is, the polygons of a collection, else None (a point or a line)."""
    if geom is None or geom.is_empty:
        return None
    if geom.geom_type in ("Polygon", "MultiPolygon"):
        return geom
    if geom.geom_type == "GeometryCollection":
        polys = [g for g in shapely.get_parts(geom) if g.geom_type in ("Polygon", "MultiPolygon")]
        parts = [p for g in polys for p in shapely.get_parts(g)]
        if not parts:
            return None
        return parts[0] if len(parts) == 1 else shapely.MultiPolygon(parts)
    return None


def _gdal_reason(exc: Exception, path: Path) -> str:
    """GDAL's complaint in a user's words: no temporary paths, no advice about driver prefixes."""
    text = str(exc).split("\n")[0].replace(str(path), path.name).split("; It might help")[0]
    if "not recognized as being in a supported file format" in text:
        return "it is not in this format, or it is damaged"
    if "file is not a database" in text:
        return "it is not an SQLite database"
    return text[:200]


def _layer_features(path: Path, layer: str, fmt: str, where: str) -> tuple[list[FileFeature], int]:
    """The polygons of one layer, and how many of its features had a geometry GDAL could not read."""
    try:
        meta, _fids, wkb, columns = ogr_raw.read(path, layer=layer)
    except (DataLayerError, DataSourceError, OgrGeometryError) as exc:
        raise GeometryError(f"layer {layer!r} cannot be read: {_gdal_reason(exc, path)}") from exc
    if wkb is None or len(wkb) == 0:
        return [], 0
    geoms = shapely.from_wkb(wkb, on_invalid="ignore")
    missing = shapely.is_missing(geoms) | shapely.is_empty(geoms)  # GDAL gives an empty one it cannot read
    present = geoms[~missing]
    if len(present) == 0:
        return [], int(missing.sum())
    geoms = _to_wgs84(geoms, _transformer(meta.get("crs"), present, where), where)
    names = [str(n) for n in meta["fields"]]
    features = []
    for k, geom in enumerate(geoms):
        if missing[k]:
            continue
        props = {n: columns[j][k] for j, n in enumerate(names)}
        name = name_from_properties({n: v for n, v in props.items() if isinstance(v, str)})
        if fmt == "gpx":
            features.append(_track_feature(geom, name))
            continue
        poly = _polygon_part(geom)
        if name is None:  # no name in the attributes: the layer's (a Shapefile's, a GeoPackage table's)
            name = layer if len(geoms) == 1 else f"{layer} {k + 1}"
        if poly is not None:
            features.append(FileFeature(name=name, geometry=json.loads(shapely.to_geojson(poly))))
    return features, int(missing.sum())


def _track_feature(geom: Any, name: str | None) -> FileFeature:
    """A GPX track recorded while driving a boundary, as the polygon it encloses (or the reason it cannot)."""
    points = [tuple(c) for line in shapely.get_parts(geom) for c in shapely.get_coordinates(line)]
    try:
        return FileFeature(name=name, geometry=boundary_from_track(points), source="track")
    except GeometryError as exc:
        return FileFeature(name=name, geometry=None, source="track", problem=str(exc))


def _layers(path: Path, fmt: str) -> list[str]:
    try:
        layers = pyogrio.list_layers(path)
        driver = pyogrio.read_info(path, layer=0).get("driver") if len(layers) else DRIVERS[fmt]
    except (DataLayerError, DataSourceError) as exc:
        raise GeometryError(f"file cannot be read: {_gdal_reason(exc, path)}") from exc
    if driver != DRIVERS[fmt]:
        raise GeometryError(f"file is not a {fmt} file (it reads as {driver})")
    if fmt == "gpx":
        return [name for name, _ in layers if name == "tracks"]
    return [str(name) for name, _ in layers]


def read_vector_file(raw: bytes, fmt: str) -> list[FileFeature]:
    """Every polygon of a KML, KMZ, zipped Shapefile, GeoPackage or GPX file (tracks made into boundaries)."""
    with tempfile.TemporaryDirectory(prefix="mowfleet-import-") as tmp:
        features: list[FileFeature] = []
        unreadable = 0
        for path in _sources(raw, fmt, Path(tmp)):
            where = path.name if fmt in ("shapefile", "kmz") else "file"
            for layer in _layers(path, fmt):
                found, bad = _layer_features(path, layer, fmt, where if fmt != "gpkg" else f"layer {layer!r}")
                features += found
                unreadable += bad
                if len(features) > MAX_FEATURES:
                    raise GeometryError(f"file holds more than {MAX_FEATURES} polygons")
        if not features and unreadable:
            raise GeometryError(
                f"holds no polygon that can be read: {unreadable} feature(s) have a geometry that cannot be "
                "read (a ring that does not close, or a coordinate that is not a number)"
            )
        return features
