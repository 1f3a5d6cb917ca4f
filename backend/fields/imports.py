"""A boundary file uploaded for import: its format (given or detected from the content), its polygons, each
checked as a field would be, and the choice of which of them become fields."""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from pathlib import PurePosixPath

import defusedxml.ElementTree as SafeET

from backend.fields.features import FORMAT_LABELS, FileFeature
from backend.fields.formats import parse_geojson_bytes, parse_nmea_bytes
from backend.fields.gis import read_vector_file
from backend.fields.validation import GeometryError, ValidField, validate_field_geometry

FORMAT_ALIASES = {"shp": "shapefile", "zip": "shapefile", "geopackage": "gpkg", "json": "geojson"}
XML_FORMATS = ("kml", "gpx")


@dataclass(frozen=True)
class Candidate:
    """One polygon of a file as it would be imported: its name, and the field it makes or why it cannot."""

    index: int
    name: str
    geometry_type: str
    source: str
    valid: ValidField | None
    problem: str | None


def _xml_root(raw: bytes) -> str | None:
    """The local name of an XML document's root element, None when it is not XML."""
    head = raw[:4096].lstrip(b"\xef\xbb\xbf \t\r\n")
    if not head.startswith(b"<"):
        return None
    try:
        root = SafeET.fromstring(raw)
    except Exception:  # defusedxml raises its own errors for entity tricks
        return None
    return root.tag.rsplit("}", 1)[-1].lower()


def detect_format(raw: bytes, filename: str | None = None) -> str:
    """The format of a file from its content (the file name's extension only breaks a tie)."""
    if raw.startswith(b"PK\x03\x04") or raw.startswith(b"PK\x05\x06"):
        try:
            names = [n.lower() for n in zipfile.ZipFile(io.BytesIO(raw)).namelist()]
        except zipfile.BadZipFile:
            names = []
        if any(n.endswith(".shp") for n in names):
            return "shapefile"
        if any(n.endswith(".kml") for n in names):
            return "kmz"
        raise GeometryError("zip archive holds neither a Shapefile (.shp) nor a KML document (a KMZ)")
    if raw.startswith(b"SQLite format 3\x00"):
        return "gpkg"
    text = raw[:4096].lstrip(b"\xef\xbb\xbf \t\r\n")
    if text.startswith((b"{", b"[")):
        return "geojson"
    if text.startswith(b"$") or b"\n$G" in text:
        return "nmea"
    if text.startswith(b"<"):
        root = _xml_root(raw)
        if root in XML_FORMATS:
            return root
        ext = PurePosixPath(filename or "").suffix.lower().lstrip(".")
        if ext in XML_FORMATS:
            return ext
        if root is None:
            raise GeometryError("file looks like XML but is not well-formed")
        raise GeometryError(f"XML file is neither KML nor GPX (its root element is <{root[:40]}>)")
    raise GeometryError(
        "file format not recognised: expected GeoJSON, KML, KMZ, a zipped Shapefile, GeoPackage, GPX or NMEA"
    )


def normalise_format(fmt: str | None) -> str | None:
    if fmt is None or not fmt.strip():
        return None
    key = FORMAT_ALIASES.get(fmt.strip().lower(), fmt.strip().lower())
    if key not in FORMAT_LABELS:
        raise GeometryError(f"format must be one of {', '.join(FORMAT_LABELS)}, got {fmt[:20]!r}")
    return key


def read_features(raw: bytes, fmt: str) -> list[FileFeature]:
    """Every polygon of a file of the given format (a recorded track as its boundary)."""
    if fmt == "geojson":
        return parse_geojson_bytes(raw)
    if fmt == "nmea":
        return parse_nmea_bytes(raw)
    return read_vector_file(raw, fmt)


def _candidate(index: int, feature: FileFeature, default_name: str) -> Candidate:
    name = feature.name or default_name
    if feature.geometry is None:
        return Candidate(index, name, "Polygon", feature.source, None, feature.problem)
    gtype = str(feature.geometry.get("type"))
    try:
        return Candidate(index, name, gtype, feature.source, validate_field_geometry(feature.geometry), None)
    except GeometryError as exc:
        return Candidate(index, name, gtype, feature.source, None, str(exc))


def candidates(raw: bytes, fmt: str | None, filename: str | None) -> tuple[str, list[Candidate]]:
    """The file's format and its polygons, each checked as a field; GeometryError names the file type."""
    fmt = normalise_format(fmt)
    if fmt is None:
        fmt = detect_format(raw, filename)
    try:
        features = read_features(raw, fmt)
    except GeometryError as exc:
        raise GeometryError(f"{FORMAT_LABELS[fmt]}: {exc}") from exc
    if not features:
        raise GeometryError(f"{FORMAT_LABELS[fmt]} holds no polygon (points and lines are not fields)")
    stem = PurePosixPath(filename or "").stem or "imported field"
    return fmt, [
        _candidate(k, f, stem if len(features) == 1 else f"{stem} {k + 1}") for k, f in enumerate(features)
    ]


def choose(cands: list[Candidate], fmt: str, chosen: list[int], take_all: bool) -> list[Candidate]:
    """The candidates to import: those asked for by index, all, or the only one; every one must be a field."""
    label = FORMAT_LABELS[fmt]
    if take_all:
        picked = cands
    elif chosen:
        bad = [i for i in chosen if not 0 <= i < len(cands)]
        if bad:
            last = len(cands) - 1
            raise GeometryError(f"{label} has features 0 to {last}; there is no feature {bad[0]}")
        picked = [cands[i] for i in dict.fromkeys(chosen)]
    elif len(cands) == 1:
        picked = cands
    else:
        listing = "; ".join(f"{c.index}: {c.name}" for c in cands[:50])
        more = f"; and {len(cands) - 50} more" if len(cands) > 50 else ""
        raise GeometryError(
            f"{label} holds {len(cands)} polygons; choose with feature=INDEX (repeatable) or all=true: "
            f"{listing}{more}"
        )
    broken = [c for c in picked if c.valid is None]
    if broken:
        c = broken[0]
        raise GeometryError(f"{label}, feature {c.index} ({c.name}): {c.problem}")
    return picked
