import io
import itertools
import json
import math
import zipfile

import pytest
from pynmeagps import GET, NMEAMessage
from shapely.geometry import Polygon

from protocol.geo import LocalFrame

FRAME = LocalFrame(-1.5, 52.0)


def rect_loop(w=60.0, h=40.0, step=0.3):
    pts = []
    corners = [(0, 0), (w, 0), (w, h), (0, h), (0, 0)]
    for (x0, y0), (x1, y1) in itertools.pairwise(corners):
        n = max(1, int(math.dist((x0, y0), (x1, y1)) / step))
        pts += [(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n) for k in range(n)]
    pts.append((0.05, 0.02))  # the driver stops a few cm from where they started
    return pts


def gga(lon, lat, quality=4, second=0):
    return NMEAMessage(
        "GN",
        "GGA",
        GET,
        hpnmeamode=True,
        time=f"12:{second // 60 % 60:02d}:{second % 60:02d}",
        lat=lat,
        NS="N" if lat >= 0 else "S",
        lon=lon,
        EW="E" if lon >= 0 else "W",
        quality=quality,
        numSV=14,
        HDOP=0.6,
        alt=80.0,
        altUnit="M",
        sep=47.0,
        sepUnit="M",
        diffAge=1.0,
        diffStation=1,
    ).serialize()


def nmea_log(points_xy, bad_lines=True):
    lines = [gga(*FRAME.to_wgs84(30, 20), quality=1)]  # a float fix before RTK is fixed: skipped
    for i, (x, y) in enumerate(points_xy):
        lon, lat = FRAME.to_wgs84(x, y)
        lines.append(gga(lon, lat, second=i))
        if bad_lines and i == 10:
            lines.append(b"$GNGGA,garbage*00\r\n")
            lines.append(b"\x00\xff binary noise\r\n")
            lines.append(b"$GNRMC,120000.00,A,5200.0,N,00130.0,W,0.1,0.0,131226,,,R*00\r\n")
    return b"".join(lines)


def upload(client, headers, content, fmt, name="recorded"):
    return client.post(
        "/api/v1/fields/import",
        files={"file": (f"f.{fmt or 'bin'}", content, "application/octet-stream")},
        data={"name": name, "format": fmt},
        headers=headers,
    )


def test_nmea_boundary_becomes_a_field(client, admin_headers):
    r = upload(client, admin_headers, nmea_log(rect_loop()), "nmea")
    assert r.status_code == 201, r.text
    f = r.json()
    assert f["area_m2"] == pytest.approx(2400, rel=0.005)
    ring = f["geometry"]["coordinates"][0]
    # a straight-sided loop simplifies to its corners (within a few centimetres)
    assert len(ring) <= 8
    corners = [FRAME.to_local(*p) for p in ring]
    for cx, cy in [(0, 0), (60, 0), (60, 40), (0, 40)]:
        assert min(math.dist((cx, cy), c) for c in corners) < 0.1


def test_nmea_without_rtk_fix_or_not_closing_is_explained(client, admin_headers):
    only_float = b"".join(gga(*FRAME.to_wgs84(x, y), quality=5) for x, y in rect_loop())
    r = upload(client, admin_headers, only_float, "nmea")
    assert r.status_code == 422
    assert "no RTK-fixed (quality 4)" in r.json()["detail"] and "quality 5" in r.json()["detail"]

    open_track = nmea_log(rect_loop()[:-200])
    r = upload(client, admin_headers, open_track, "nmea")
    assert r.status_code == 422 and "does not close" in r.json()["detail"]

    r = upload(client, admin_headers, b"\x89PNG\r\n\x1a\n not nmea at all", "nmea")
    assert r.status_code == 422
    assert client.get("/api/v1/fields", headers=admin_headers).json() == []


def _field_geometry():
    shell = FRAME.coords_to_wgs84([(0, 0), (80, 0), (80, 50), (0, 50), (0, 0)])
    hole = FRAME.coords_to_wgs84([(30, 20), (40, 20), (40, 30), (30, 30), (30, 20)])
    return {"type": "Polygon", "coordinates": [[list(p) for p in shell], [list(p) for p in hole]]}


def test_geojson_and_kml_round_trip(client, admin_headers):
    feature = {"type": "Feature", "properties": {}, "geometry": _field_geometry()}
    collection = json.dumps({"type": "FeatureCollection", "features": [feature]}).encode()
    r = upload(client, admin_headers, collection, "geojson", name="from geojson")
    assert r.status_code == 201, r.text
    fid = r.json()["id"]
    assert r.json()["area_m2"] == pytest.approx(3900, rel=1e-3)

    kml = client.get(f"/api/v1/fields/{fid}/export?format=kml", headers=admin_headers)
    assert kml.status_code == 200 and "innerBoundaryIs" in kml.text
    r2 = upload(client, admin_headers, kml.content, "kml", name="from kml")
    assert r2.status_code == 201, r2.text
    assert r2.json()["area_m2"] == pytest.approx(r.json()["area_m2"], rel=1e-6)
    assert r2.json()["geometry"]["coordinates"][1][0] == pytest.approx(
        r.json()["geometry"]["coordinates"][1][0], abs=1e-9
    )

    gj = client.get(f"/api/v1/fields/{fid}/export?format=geojson", headers=admin_headers)
    assert gj.json()["type"] == "Feature" and gj.json()["geometry"] == r.json()["geometry"]
    assert client.get(f"/api/v1/fields/{fid}/export?format=shp", headers=admin_headers).status_code == 422


VRT = (
    b"<OGRVRTDataSource><OGRVRTLayer name='x'><SrcDataSource>/etc/passwd</SrcDataSource>"
    b"</OGRVRTLayer></OGRVRTDataSource>"
)


def zipped(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def deflate64_zip() -> bytes:
    """A zip whose member says it is compressed with Deflate64 (method 9), which zipfile cannot unpack."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("field.shp", b"x" * 10)
    raw = bytearray(buf.getvalue())
    raw[8:10] = (9).to_bytes(2, "little")  # the local header's method
    cd = raw.index(b"PK\x01\x02")
    raw[cd + 10 : cd + 12] = (9).to_bytes(2, "little")  # the central directory's
    return bytes(raw)


@pytest.mark.parametrize(
    ("content", "fmt", "message"),
    [
        (b"{not json", "geojson", "GeoJSON file: file is not valid GeoJSON"),
        (b'{"type": "FeatureCollection", "features": []}', "geojson", "no features"),
        (b"<kml><Document></Document></kml>", "kml", "KML file holds no polygon"),
        (b"<kml><Placemark><Polygon>", "kml", "KML file: file is not valid XML"),
        (
            b'<?xml version="1.0"?><!DOCTYPE x [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]><kml>&b;</kml>',
            "kml",
            "KML file: file is not valid XML",
        ),
        (
            b"<kml><Placemark><Polygon><outerBoundaryIs><LinearRing><coordinates>1,x 2,3"
            b"</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>",
            "kml",
            "1 feature(s) have a geometry that cannot be read",
        ),
        (b"whatever", "shapefile", "zipped Shapefile: file is not a valid zip archive"),
        (b"SQLite format 3\x00" + bytes(200), "gpkg", "GeoPackage: file cannot be read"),
        (b'<gpx xmlns="http://www.topografix.com/GPX/1/1" version="1.1"/>', "gpx", "GPX file holds no"),
        (b"whatever", "dwg", "format must be one of geojson, kml, kmz, shapefile, gpkg, gpx, nmea"),
        (b"\x89PNG\r\n\x1a\n", "", "file format not recognised"),
        (b"<html><body/></html>", "", "XML file is neither KML nor GPX"),
        # a GDAL VRT names other files for GDAL to read: in disguise it is refused before GDAL opens it
        (VRT, "kml", "KML file: upload.kml is not KML: its root element is <OGRVRTDataSource>"),
        (VRT, "gpx", "GPX file: upload.gpx is not GPX"),
        (zipped({"doc.kml": VRT}), "", "KMZ file: doc.kml is not KML"),
        (zipped({"farm.shp": VRT, "farm.dbf": b""}), "", "farm.shp is not a Shapefile .shp"),
        (zipped({"notes.txt": b"x"}), "shapefile", "zip archive holds no Shapefile (.shp) (it holds notes"),
        (deflate64_zip(), "shapefile", "cannot unpack 'field.shp' from the zip: compression method 9"),
    ],
)
def test_bad_files_are_named(client, admin_headers, content, fmt, message):
    r = upload(client, admin_headers, content, fmt)
    assert r.status_code == 422, r.text
    assert message in r.json()["detail"]
    assert client.get("/api/v1/fields", headers=admin_headers).json() == []


def test_a_loop_that_ends_across_its_start_is_closed_and_a_figure_eight_is_refused():
    from backend.fields.formats import boundary_from_track
    from backend.fields.validation import GeometryError

    # 1.1 turns of a slowly widening circle: the end crosses the beginning near the start point
    spiral = [
        FRAME.to_wgs84(
            (3.4 + 0.15 * k / 400) * math.cos(2.2 * math.pi * k / 400),
            (3.4 + 0.15 * k / 400) * math.sin(2.2 * math.pi * k / 400),
        )
        for k in range(400)
    ]
    ring = boundary_from_track(spiral)["coordinates"][0]
    area = Polygon(FRAME.coords_to_local(ring)).area
    assert abs(area - math.pi * 3.45**2) / (math.pi * 3.45**2) < 0.05
    # a figure eight crosses itself far from where it started
    eight = [
        FRAME.to_wgs84(
            20 * math.sin(2 * math.pi * (k + 100) / 400), 8 * math.sin(4 * math.pi * (k + 100) / 400)
        )
        for k in range(401)
    ]
    with pytest.raises(GeometryError, match="crosses itself at"):
        boundary_from_track(eight)


def test_a_boundary_driven_round_more_than_once_is_its_first_loop():
    """An operator who drives on past the start, even round a second time, gets the loop once."""
    from backend.fields.formats import boundary_from_track

    r = 3.43  # the recording test's circle: 25 degrees of steering on a 1.6 m wheelbase
    for turns in (1.05, 1.5, 1.95, 2.6):
        n = int(400 * turns)
        wobble = [0.01 * math.sin(37.0 * k) for k in range(n)]  # a centimetre of GNSS noise
        angle = [2 * math.pi * k / 400 for k in range(n)]
        loop = [
            FRAME.to_wgs84((r + w) * math.cos(a), (r + w) * math.sin(a))
            for w, a in zip(wobble, angle, strict=True)
        ]
        ring = boundary_from_track(loop)["coordinates"][0]
        area = Polygon(FRAME.coords_to_local(ring)).area
        assert abs(area - math.pi * r**2) / (math.pi * r**2) < 0.05, turns


def test_a_loop_driven_in_bursts_with_the_mower_jittering_while_it_stands_is_a_field():
    """Hold-to-drive moves the mower in bursts; while it stands, its RTK position wobbles by a centimetre or
    two, which zig-zags the track across itself: that jitter is not the boundary."""
    from backend.fields.formats import boundary_from_track

    r, track = 2.77, []
    for k in range(60):  # 0.3 m bursts, then eight samples standing still
        a = 2 * math.pi * k / 58
        x, y = r * math.sin(a), r - r * math.cos(a)
        wobble = [(0.015 * math.sin(7.0 * (k + j)), 0.015 * math.cos(5.0 * (k + j))) for j in range(9)]
        track += [(x + dx, y + dy) for dx, dy in wobble]
    ring = boundary_from_track([FRAME.to_wgs84(x, y) for x, y in track])["coordinates"][0]
    area = Polygon(FRAME.coords_to_local(ring)).area
    assert abs(area - math.pi * r**2) / (math.pi * r**2) < 0.05
