"""Hypothesis fuzzing of the field parsers: any input is either a valid field or a GeometryError.

No other exception may escape (the API would answer 500), and whatever is accepted really is a
field: a valid polygon of finite positions, closed rings, an area within the accepted range.
"""

from __future__ import annotations

import json
import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.fields.imports import candidates
from backend.fields.validation import MAX_AREA_M2, MIN_AREA_M2, GeometryError, validate_field_geometry


def parse_upload(raw: bytes, fmt: str | None):
    """The one polygon of an uploaded file, as the import makes a field of it."""
    fmt, found = candidates(raw, fmt, "upload")
    if len(found) != 1 or found[0].valid is None:
        raise GeometryError(found[0].problem or "several polygons")
    return found[0].valid.geometry


FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=12), inner, max_size=4),
    max_leaves=40,
)
# near a real field: small offsets around one place, sometimes wild values
coordinate = st.one_of(
    st.floats(min_value=-0.002, max_value=0.002).map(lambda d: 8.54 + d),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-1000, max_value=1000),
    st.sampled_from([180.0, -180.0, 90.0, -90.0, 180.0000001, 1e308, -0.0]),
)
position = st.lists(coordinate, min_size=0, max_size=4)


@st.composite
def rings(draw, closed: bool | None = None) -> list:
    pts = draw(st.lists(position, min_size=0, max_size=12))
    if pts and draw(st.booleans()) if closed is None else closed:
        pts = [*pts, pts[0]]
    return pts


@st.composite
def polygon_like(draw) -> dict:
    """GeoJSON-shaped objects, mostly plausible, with every part open to damage."""
    kind = draw(st.sampled_from(["Polygon", "MultiPolygon", "Point", "Feature", "polygon", None]))
    n_rings = draw(st.integers(min_value=0, max_value=3))
    poly = [draw(rings()) for _ in range(n_rings)]
    coords = [poly, [draw(rings())]] if kind == "MultiPolygon" else poly
    if draw(st.integers(min_value=0, max_value=9)) == 0:
        coords = draw(json_values)
    return {"type": kind, "coordinates": coords}


@st.composite
def jittered_square(draw) -> dict:
    """A closed 4-to-12-gon around a point at metre scale, which is often valid and often not."""
    lon0 = draw(st.floats(min_value=-179.0, max_value=179.0))
    lat0 = draw(st.floats(min_value=-85.0, max_value=85.0))
    size = draw(st.sampled_from([1e-9, 1e-6, 1e-5, 1e-4, 1e-3, 0.1, 5.0]))
    n = draw(st.integers(min_value=3, max_value=12))
    jitter = draw(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=n, max_size=n))
    ring = []
    for k, (jx, jy) in enumerate(jitter):
        a = 2 * math.pi * k / n
        ring.append([lon0 + size * (math.cos(a) + 0.7 * jx), lat0 + size * (math.sin(a) + 0.7 * jy)])
    ring.append(ring[0])
    return {"type": "Polygon", "coordinates": [ring]}


def _assert_a_real_field(field) -> None:
    assert field.local.is_valid and not field.local.is_empty
    assert MIN_AREA_M2 <= field.area_m2 <= MAX_AREA_M2
    coords = field.geometry["coordinates"]
    polys = [coords] if field.geometry["type"] == "Polygon" else coords
    for rings_ in polys:
        for ring in rings_:
            assert ring[0] == ring[-1] and len(ring) >= 4
            for lon, lat in ring:
                assert math.isfinite(lon) and math.isfinite(lat)
                assert -180 <= lon <= 180 and -90 <= lat <= 90


def _validate_or_explain(geometry) -> None:
    try:
        field = validate_field_geometry(geometry)
    except GeometryError as exc:
        assert str(exc), "a refusal must say why"
        return
    _assert_a_real_field(field)


@FUZZ
@given(json_values)
def test_any_json_value_is_a_field_or_a_clear_refusal(value):
    _validate_or_explain(value)


@FUZZ
@given(polygon_like())
def test_damaged_geojson_is_a_field_or_a_clear_refusal(geometry):
    _validate_or_explain(geometry)


@FUZZ
@given(jittered_square())
def test_jittered_polygons_anywhere_are_a_field_or_a_clear_refusal(geometry):
    _validate_or_explain(geometry)


@FUZZ
@given(
    st.binary(max_size=600),
    st.sampled_from(["geojson", "kml", "kmz", "shapefile", "gpkg", "gpx", "nmea", None]),
)
def test_random_upload_bytes_are_refused_clearly(raw, fmt):
    try:
        parse_upload(raw, fmt)
    except GeometryError as exc:
        assert str(exc)


@FUZZ
@given(polygon_like(), st.sampled_from(["Feature", "FeatureCollection", "bare"]))
def test_uploaded_geojson_files_parse_or_are_refused_clearly(geometry, wrapper):
    doc: object = geometry
    if wrapper == "Feature":
        doc = {"type": "Feature", "properties": {}, "geometry": geometry}
    elif wrapper == "FeatureCollection":
        doc = {"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": geometry}]}
    try:
        raw = json.dumps(doc).encode()
    except ValueError:
        return  # not representable as JSON text
    try:
        _validate_or_explain(parse_upload(raw, "geojson"))
    except GeometryError as exc:
        assert str(exc)


@FUZZ
@given(
    st.lists(
        st.tuples(st.floats(-0.001, 0.001), st.floats(-0.001, 0.001), st.sampled_from([0, 1, 2, 4, 5])),
        max_size=60,
    )
)
def test_recorded_nmea_boundaries_become_a_field_or_a_clear_refusal(fixes):
    """A track of GGA fixes of any quality, any shape: a boundary comes back valid, or a reason does."""
    from onboard_agent.sim import nmea_emit

    lines = [
        nmea_emit.gga(36000.0 + i, 47.37 + dlat, 8.54 + dlon, q) for i, (dlon, dlat, q) in enumerate(fixes)
    ]
    try:
        geometry = parse_upload(b"".join(lines), "nmea")
    except GeometryError as exc:
        assert str(exc)
        return
    _validate_or_explain(geometry)
