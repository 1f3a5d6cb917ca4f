"""What a boundary file holds, named polygons, and recorded tracks made into polygons."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

# format key -> what a user calls such a file (every message about a file starts with it)
FORMAT_LABELS = {
    "geojson": "GeoJSON file",
    "kml": "KML file",
    "kmz": "KMZ file",
    "shapefile": "zipped Shapefile",
    "gpkg": "GeoPackage",
    "gpx": "GPX file",
    "nmea": "NMEA log",
}
# the most polygons one file may offer: a golf course or a farm has hundreds, not tens of thousands
MAX_FEATURES = 5000


@dataclass(frozen=True)
class FileFeature:
    """One polygon of a file, in WGS84 GeoJSON; or a track that could not be made into one (``problem``)."""

    name: str | None
    geometry: dict[str, Any] | None
    source: str = "polygon"  # "polygon" or "track" (a boundary recorded by driving it)
    problem: str | None = None


def name_from_properties(props: dict[str, Any]) -> str | None:
    """A feature's name from its attributes: a `name` field in any case, else the first text attribute."""
    by_lower = {str(k).lower(): v for k, v in props.items()}
    for key in ("name", "title", "label"):
        value = by_lower.get(key)
        if isinstance(value, str) and value.strip():
            return value.strip()[:200]
    for key, value in by_lower.items():
        if "name" in key and isinstance(value, str) and value.strip():
            return value.strip()[:200]
    for value in props.values():
        if isinstance(value, str) and value.strip() and len(value.strip()) <= 200:
            return value.strip()
    return None
