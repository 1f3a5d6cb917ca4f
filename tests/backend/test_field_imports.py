"""Boundary files that other software wrote (tests/data/fields/README.md) import polygon by polygon, with the
names the file gives them, reprojected to WGS84 from the file's own CRS."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pyproj import Transformer
from shapely.geometry import Polygon, shape

from protocol.geo import LocalFrame

DATA = Path(__file__).resolve().parents[1] / "data" / "fields"
KML_POLYGONS = [
    "Building 40",
    "Building 41",
    "Building 42",
    "Building 43",
    "The Pentagon",
    "Absolute",
    "Absolute Extruded",
    "Relative",
    "Relative Extruded",
]


def _post(client, headers, path, filename, data=None):
    content = (DATA / filename).read_bytes()
    return client.post(
        path,
        files={"file": (filename, content, "application/octet-stream")},
        data=data or {},
        headers=headers,
    )


def preview(client, headers, filename, **data):
    r = _post(client, headers, "/api/v1/fields/import/preview", filename, data)
    assert r.status_code == 200, r.text
    return r.json()


def import_file(client, headers, filename, **data):
    return _post(client, headers, "/api/v1/fields/import", filename, data)


def fields(client, headers):
    return client.get("/api/v1/fields", headers=headers).json()


def test_google_kml_samples_offer_their_nine_polygons_by_name(client, admin_headers):
    # the file starts with three point placemarks and six paths, and nests its polygons three folders deep
    p = preview(client, admin_headers, "KML_Samples.kml")
    assert p["format"] == "kml"
    assert [f["name"] for f in p["features"]] == KML_POLYGONS
    assert [f["index"] for f in p["features"]] == list(range(9))
    assert all(f["geometry_type"] == "Polygon" and f["problem"] is None for f in p["features"])
    pentagon = p["features"][4]["geometry"]
    assert len(pentagon["coordinates"]) == 2  # the courtyard is an inner ring: an exclusion zone
    # Building 40 as Google drew it, computed independently in a local frame
    b40 = p["features"][0]
    assert b40["geometry"]["coordinates"][0][0] == [-122.0848938459612, 37.42257124044786]
    assert b40["area_m2"] == pytest.approx(_local_area(b40["geometry"]), rel=2e-3)


def test_several_polygons_and_no_choice_is_refused_with_the_choices(client, admin_headers):
    r = import_file(client, admin_headers, "KML_Samples.kml")
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert "KML file holds 9 polygons" in detail and "feature=" in detail and "all=true" in detail
    assert "4: The Pentagon" in detail and "0: Building 40" in detail
    assert fields(client, admin_headers) == []


def test_chosen_polygons_become_one_field_each_with_their_names(client, admin_headers):
    r = import_file(client, admin_headers, "KML_Samples.kml", feature=["4", "1"])
    assert r.status_code == 201, r.text
    made = r.json()
    assert [f["name"] for f in made] == ["The Pentagon", "Building 41"]
    assert len(made[0]["geometry"]["coordinates"]) == 2
    r = import_file(client, admin_headers, "KML_Samples.kml", feature="8")
    assert r.status_code == 201 and r.json()["name"] == "Relative Extruded"  # one choice: one field
    assert sorted(f["name"] for f in fields(client, admin_headers)) == [
        "Building 41",
        "Relative Extruded",
        "The Pentagon",
    ]
    r = import_file(client, admin_headers, "KML_Samples.kml", feature="9")
    assert r.status_code == 422 and "features 0 to 8; there is no feature 9" in r.json()["detail"]


def test_a_kmz_is_read_like_its_kml(client, admin_headers):
    p = preview(client, admin_headers, "KML_Samples.kmz")
    assert p["format"] == "kmz" and [f["name"] for f in p["features"]] == KML_POLYGONS
    r = import_file(client, admin_headers, "KML_Samples.kmz", all="true")
    assert r.status_code == 201, r.text
    assert [f["name"] for f in r.json()] == KML_POLYGONS
    assert len(fields(client, admin_headers)) == 9


def test_a_shapefile_in_web_mercator_is_reprojected_from_its_prj(client, admin_headers):
    p = preview(client, admin_headers, "prenz_bound.zip")
    assert p["format"] == "shapefile"
    assert [(f["name"], f["geometry_type"]) for f in p["features"]] == [("Helmholtzplatz", "Polygon")]
    r = import_file(client, admin_headers, "prenz_bound.zip")  # one polygon: no choice needed, as before
    assert r.status_code == 201, r.text
    field = r.json()
    assert field["name"] == "Helmholtzplatz"
    lon, lat = shape(field["geometry"]).centroid.coords[0]
    assert 13.38 < lon < 13.48 and 52.52 < lat < 52.57  # Prenzlauer Berg, Berlin
    # Web Mercator stretches lengths by 1/cos(lat): its area shrinks by cos(lat)^2 to the true one
    merc = _mercator_area(field["geometry"])
    assert field["area_m2"] == pytest.approx(merc * math.cos(math.radians(lat)) ** 2, rel=0.01)


def test_a_projected_shapefile_lists_all_its_polygons_and_imports_the_chosen(client, admin_headers):
    p = preview(client, admin_headers, "vautm17n.zip")
    names = [f["name"] for f in p["features"]]
    assert len(names) == 136 and names[:3] == ["Frederick", "Loudoun", "Clarke"]
    by_name = {f["name"]: f for f in p["features"]}
    # counties are larger than any field: each is listed with the reason it cannot be one
    assert "at most 100 km2" in by_name["Frederick"]["problem"] and by_name["Frederick"]["area_m2"] is None
    win, falls = by_name["Winchester"], by_name["Falls Chruch"]
    assert win["problem"] is None and 20e6 < win["area_m2"] < 30e6
    lon, lat = shape(win["geometry"]).centroid.coords[0]
    assert -78.2 < lon < -78.1 and 39.1 < lat < 39.25  # Winchester, Virginia

    # one that cannot be a field among those chosen: nothing at all is written
    r = import_file(client, admin_headers, "vautm17n.zip", feature=[str(win["index"]), "0"])
    assert r.status_code == 422
    assert "zipped Shapefile, feature 0 (Frederick): field area is" in r.json()["detail"]
    assert fields(client, admin_headers) == []

    r = import_file(client, admin_headers, "vautm17n.zip", feature=[str(win["index"]), str(falls["index"])])
    assert r.status_code == 201, r.text
    assert [f["name"] for f in r.json()] == ["Winchester", "Falls Chruch"]
    assert r.json()[0]["area_m2"] == pytest.approx(win["area_m2"], rel=1e-9)


def test_a_geopackage_in_utm_imports_every_polygon_with_its_name(client, admin_headers):
    p = preview(client, admin_headers, "virginia_cities_utm17n.gpkg")
    assert p["format"] == "gpkg"
    expected = ["Winchester", "Falls Chruch", "Fairfax City", "Alexandria"]
    expected += ["Manassas Park City", "Manassas City"]
    assert [f["name"] for f in p["features"]] == expected
    r = import_file(client, admin_headers, "virginia_cities_utm17n.gpkg", all="true")
    assert r.status_code == 201, r.text
    assert [f["name"] for f in r.json()] == expected
    shp = {f["name"]: f for f in preview(client, admin_headers, "vautm17n.zip")["features"]}
    for f in r.json():  # the same polygons as in the Shapefile they came from
        assert f["area_m2"] == pytest.approx(shp[f["name"]]["area_m2"], rel=1e-6)


def test_a_qgis_curve_polygon_is_read_and_refused_for_its_size(client, admin_headers):
    p = preview(client, admin_headers, "qgis_curvepolygon.gpkg")
    [feat] = p["features"]
    assert feat["geometry_type"] == "Polygon" and "at most 100 km2" in feat["problem"]
    r = import_file(client, admin_headers, "qgis_curvepolygon.gpkg")
    assert r.status_code == 422
    assert r.json()["detail"].startswith("GeoPackage, feature 0 (curvepolygon): field area is")


def test_a_gpx_track_driven_round_a_loop_becomes_a_field(client, admin_headers):
    p = preview(client, admin_headers, "around-visnjan-with-car.gpx")
    assert p["format"] == "gpx"
    [feat] = p["features"]
    assert feat["source"] == "track" and feat["name"] == "2020-12-18 07:24:29"
    r = import_file(client, admin_headers, "around-visnjan-with-car.gpx", name="Višnjan loop")
    assert r.status_code == 201, r.text
    field = r.json()
    assert field["name"] == "Višnjan loop"
    # the polygon the logged points enclose, computed here from the GPX text itself
    text = (DATA / "around-visnjan-with-car.gpx").read_text()
    pts = [(float(lon), float(lat)) for lat, lon in _trkpts(text)]
    assert field["area_m2"] == pytest.approx(_local_area({"type": "Polygon", "coordinates": [pts]}), rel=0.05)


def test_a_gpx_track_that_does_not_close_is_refused_with_the_reason(client, admin_headers):
    text = (DATA / "around-visnjan-with-car.gpx").read_bytes()
    open_track = text.replace(b'<trkpt lat="45.2733349521"', b'<trkpt lat="45.2833349521"')
    r = client.post(
        "/api/v1/fields/import",
        files={"file": ("drive.gpx", open_track, "application/gpx+xml")},
        headers=admin_headers,
    )
    assert r.status_code == 422
    assert "GPX file, feature 0 (2020-12-18 07:24:29): recorded track does not close" in r.json()["detail"]


@pytest.mark.parametrize(
    ("filename", "fmt"),
    [
        ("KML_Samples.kml", "kml"),
        ("KML_Samples.kmz", "kmz"),
        ("prenz_bound.zip", "shapefile"),
        ("virginia_cities_utm17n.gpkg", "gpkg"),
        ("around-visnjan-with-car.gpx", "gpx"),
    ],
)
def test_the_format_is_told_by_the_content_not_the_name(client, admin_headers, filename, fmt):
    content = (DATA / filename).read_bytes()
    r = client.post(
        "/api/v1/fields/import/preview",
        files={"file": ("upload.bin", content, "application/octet-stream")},
        headers=admin_headers,
    )
    assert r.status_code == 200, r.text
    assert r.json()["format"] == fmt


def test_a_viewer_cannot_preview_or_import(client, make_user):
    viewer = make_user("watcher", "viewer")
    assert _post(client, viewer, "/api/v1/fields/import/preview", "prenz_bound.zip").status_code == 403
    assert _post(client, viewer, "/api/v1/fields/import", "prenz_bound.zip").status_code == 403


def _trkpts(text: str) -> list[tuple[str, str]]:
    import re

    return re.findall(r'<trkpt lat="([-\d.]+)" lon="([-\d.]+)"', text)


def _local_area(geometry: dict) -> float:
    """Planar area in the local frame at the polygon's first vertex (a check of the geodesic area)."""
    frame = LocalFrame(*geometry["coordinates"][0][0][:2])
    rings = [frame.coords_to_local(ring) for ring in geometry["coordinates"]]
    return Polygon(rings[0], rings[1:]).area


def _mercator_area(geometry: dict) -> float:
    to_mercator = Transformer.from_crs("EPSG:4326", "EPSG:3857", always_xy=True)
    return Polygon([to_mercator.transform(*p[:2]) for p in geometry["coordinates"][0]]).area


def test_gdal_reads_kml_with_its_kml_driver_and_has_no_vrt():
    import pyogrio

    import backend.app  # noqa: F401  (what the server imports)

    drivers = pyogrio.list_drivers()
    assert "KML" in drivers and "GPKG" in drivers and "ESRI Shapefile" in drivers and "GPX" in drivers
    assert "LIBKML" not in drivers and "OGR_VRT" not in drivers
