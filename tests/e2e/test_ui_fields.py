"""Fields in the browser: drawing with clicks, vertex editing, exclusion zones, validation errors, files."""

import itertools
import json
import math
import re
from functools import reduce
from pathlib import Path

from playwright.sync_api import expect

from protocol.geo import LocalFrame

LAT, LON = 46.0, 7.0
# corners in pixels from the map centre; at zoom 18 and 46 deg N a pixel is about 0.415 m
RECTANGLE = [(-200, -150), (200, -150), (200, 150), (-200, 150)]
M_PER_PX = 40_075_016.686 * math.cos(math.radians(LAT)) / (256 * 2**18)


def only_field(server) -> dict:
    fields = server.api("GET", "/fields").json()
    assert len(fields) == 1, fields
    return fields[0]


def test_draw_edit_rename_export_and_delete_a_field(ui, page, server):
    ui.login("operator")
    ui.goto(LAT, LON)
    page.get_by_test_id("draw-field").click()
    expect(page.get_by_test_id("draw-hint")).to_be_visible()
    ui.click_polygon(RECTANGLE)
    draft_area = page.get_by_test_id("draft-area")
    expect(draft_area).to_contain_text("ha")
    before = draft_area.inner_text()
    ui.drag((200, 150), (260, 210))  # the draft's corners can be moved before saving
    expect(draft_area).not_to_have_text(before)
    ui.drag((260, 210), (200, 150))
    expect(draft_area).to_have_text(before)
    page.get_by_test_id("field-name").fill("South lawn")
    page.get_by_test_id("save-field").click()

    item = ui.field_item("South lawn")
    expect(item).to_contain_text(re.compile(r"\d\.\d\d ha \([\d,]+ m²\)"))
    stored = only_field(server)
    drawn_m2 = 400 * 300 * M_PER_PX**2
    assert abs(stored["area_m2"] - drawn_m2) / drawn_m2 < 0.03
    assert len(stored["geometry"]["coordinates"][0]) == 5
    expect(page.get_by_test_id("field-error")).to_be_hidden()

    # drag the south-east corner 60 px further out, then save
    page.get_by_test_id("edit-field").click()
    ui.drag((200, 150), (260, 210))
    page.get_by_test_id("field-name").fill("South lawn (extended)")
    page.get_by_test_id("save-field").click()
    expect(ui.field_item("South lawn (extended)")).to_be_visible()
    edited = only_field(server)
    assert edited["area_m2"] > stored["area_m2"] * 1.1
    assert edited["name"] == "South lawn (extended)"
    expect(page.get_by_test_id("selected-area")).to_contain_text(f"{edited['area_m2']:,.0f} m²")
    ui.screenshot("field_drawn_and_edited.png")

    with page.expect_download() as dl:
        page.get_by_test_id("export-geojson").click()
    feature = json.loads(Path(dl.value.path()).read_text())
    assert feature["type"] == "Feature"
    assert feature["geometry"] == edited["geometry"]
    assert dl.value.suggested_filename.endswith(".geojson")
    with page.expect_download() as dl:
        page.get_by_test_id("export-kml").click()
    kml = Path(dl.value.path()).read_text()
    assert "<Polygon>" in kml and "South lawn (extended)" in kml

    page.get_by_test_id("delete-field").click()
    page.get_by_test_id("confirm-delete").click()
    expect(page.get_by_test_id("field-list")).to_contain_text("No fields yet.")
    assert server.api("GET", "/fields").json() == []


def test_bad_drawings_show_the_servers_reason(ui, page, server):
    ui.login("operator")
    ui.goto(LAT, LON)
    page.get_by_test_id("draw-field").click()
    ui.click_polygon([(-150, -100), (150, 100), (150, -100), (-150, 100)])  # a bowtie
    page.get_by_test_id("save-field").click()
    error = page.get_by_test_id("field-error")
    expect(error).to_be_visible()
    expect(error).to_contain_text("crosses itself")
    expect(error).to_contain_text(re.compile(r"at \(lon 7\.\d+, lat 4[56]\.\d+\)"))  # where, in lon/lat
    ui.screenshot("field_error_bowtie.png")
    page.get_by_test_id("cancel-field").click()
    expect(error).to_be_hidden()

    for _ in range(4):  # zoom 22: a pixel is 2.6 cm
        page.locator(".leaflet-control-zoom-in").click()
        page.wait_for_timeout(250)
    page.get_by_test_id("draw-field").click()
    ui.click_polygon([(0, 0), (30, 0), (0, 30)])
    page.get_by_test_id("save-field").click()
    expect(error).to_contain_text("at least 1 m2 is needed")
    assert server.api("GET", "/fields").json() == []


def test_exclusion_zone_drawn_inside_a_field_becomes_a_hole(ui, page, server):
    ui.login("operator")
    ui.goto(LAT, LON)
    page.get_by_test_id("draw-field").click()
    ui.click_polygon(RECTANGLE)
    page.get_by_test_id("save-field").click()
    expect(page.get_by_test_id("hole-count")).to_have_text("0")

    page.get_by_test_id("draw-hole").click()
    ui.click_polygon([(-40, -30), (40, -30), (40, 30), (-40, 30)])
    expect(page.get_by_test_id("hole-count")).to_have_text("1")
    field = only_field(server)
    assert len(field["geometry"]["coordinates"]) == 2  # boundary and one exclusion zone
    outer = 400 * 300 * M_PER_PX**2
    assert abs(field["area_m2"] - (outer - 80 * 60 * M_PER_PX**2)) / outer < 0.03

    page.get_by_test_id("draw-hole").click()  # this one sticks out of the field
    ui.click_polygon([(150, 100), (300, 100), (300, 200), (150, 200)])
    expect(page.get_by_test_id("field-error")).to_contain_text("exclusion zone 2")
    expect(page.get_by_test_id("hole-count")).to_have_text("1")


def _nmea_loop(lat0: float, lon0: float, width_m: float, height_m: float) -> bytes:
    """A recorded drive round a rectangle: GGA sentences with RTK fixed quality, one every metre."""
    frame = LocalFrame(lon0, lat0)
    corners = [(0, 0), (width_m, 0), (width_m, height_m), (0, height_m), (0, 0)]
    points = []
    for (x0, y0), (x1, y1) in itertools.pairwise(corners):
        steps = int(max(abs(x1 - x0), abs(y1 - y0)))
        points += [(x0 + (x1 - x0) * k / steps, y0 + (y1 - y0) * k / steps) for k in range(steps)]
    points.append((0.0, 0.0))
    lines = []
    for i, (x, y) in enumerate(points):
        lon, lat = frame.to_wgs84(x, y)
        body = (
            f"GNGGA,{12 + i // 3600:02d}{i // 60 % 60:02d}{i % 60:02d}.00,"
            f"{int(lat):02d}{(lat % 1) * 60:010.7f},N,{int(lon):03d}{(lon % 1) * 60:010.7f},E,"
            "4,14,0.7,512.300,M,48.100,M,1.0,0000"
        )
        checksum = reduce(lambda a, c: a ^ ord(c), body, 0)
        lines.append(f"${body}*{checksum:02X}\r\n")
    return "".join(lines).encode()


def test_import_geojson_kml_and_nmea_files(ui, page, server, tmp_path):
    ring = [[7.01, 46.01], [7.013, 46.01], [7.013, 46.012], [7.01, 46.012], [7.01, 46.01]]
    hole = [[7.011, 46.0105], [7.0115, 46.0105], [7.0115, 46.011], [7.011, 46.011], [7.011, 46.0105]]
    geojson = tmp_path / "North paddock.geojson"
    geojson.write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {},
                        "geometry": {"type": "Polygon", "coordinates": [ring, hole]},
                    }
                ],
            }
        )
    )
    ui.login("operator")
    page.get_by_test_id("import-toggle").click()
    page.get_by_test_id("import-file").set_input_files(str(geojson))
    expect(page.get_by_test_id("import-name")).to_have_value("North paddock")
    expect(page.get_by_test_id("import-format")).to_have_value("geojson")  # told by the content
    expect(page.get_by_test_id("import-feature")).to_have_count(1)
    expect(page.get_by_test_id("import-feature")).to_be_checked()
    page.get_by_test_id("import-submit").click()
    expect(ui.field_item("North paddock")).to_contain_text("ha")
    expect(page.get_by_test_id("hole-count")).to_have_text("1")
    stored = only_field(server)
    assert stored["geometry"]["coordinates"] == [ring, hole]
    ui.screenshot("field_imported.png")

    kml = tmp_path / "orchard.kml"
    kml.write_text(
        '<?xml version="1.0"?><kml xmlns="http://www.opengis.net/kml/2.2"><Placemark><name>orchard</name><Polygon>'
        "<outerBoundaryIs><LinearRing><coordinates>7.02,46.02 7.021,46.02 7.021,46.021 7.02,46.02"
        "</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>"
    )
    page.get_by_test_id("import-toggle").click()
    page.get_by_test_id("import-file").set_input_files(str(kml))
    expect(page.get_by_test_id("import-format")).to_have_value("kml")
    page.get_by_test_id("import-submit").click()
    expect(ui.field_item("orchard")).to_be_visible()

    nmea = tmp_path / "boundary-drive.nmea"
    nmea.write_bytes(_nmea_loop(46.03, 7.03, 60.0, 40.0))
    page.get_by_test_id("import-toggle").click()
    page.get_by_test_id("import-file").set_input_files(str(nmea))
    expect(page.get_by_test_id("import-format")).to_have_value("nmea")
    page.get_by_test_id("import-name").fill("Recorded boundary")
    page.get_by_test_id("import-submit").click()
    expect(ui.field_item("Recorded boundary")).to_contain_text(re.compile(r"2,[34]\d\d m²"))

    broken = tmp_path / "track.geojson"
    broken.write_text(json.dumps({"type": "LineString", "coordinates": [[7.0, 46.0], [7.1, 46.1]]}))
    page.get_by_test_id("import-toggle").click()
    page.get_by_test_id("import-file").set_input_files(str(broken))
    expect(page.get_by_test_id("field-error")).to_contain_text("GeoJSON file holds no polygon")
    expect(page.get_by_test_id("import-submit")).to_be_disabled()
    assert len(server.api("GET", "/fields").json()) == 3


KML_SAMPLES = Path(__file__).resolve().parents[1] / "data" / "fields" / "KML_Samples.kml"


def test_a_file_of_many_polygons_is_previewed_and_the_checked_ones_imported(ui, page, server):
    """Google's KML samples: nine polygons behind points and paths in nested folders, each a checkbox and a
    dashed outline on the map; the operator unchecks some and imports the rest, one field each."""
    ui.login("operator")
    page.get_by_test_id("import-toggle").click()
    page.get_by_test_id("import-file").set_input_files(str(KML_SAMPLES))
    boxes = page.get_by_test_id("import-feature")
    expect(boxes).to_have_count(9)
    expect(page.get_by_test_id("import-format")).to_have_value("kml")
    expect(page.get_by_test_id("import-summary")).to_contain_text("9 polygons in the file; 9 checked")
    expect(page.get_by_test_id("import-name")).to_be_disabled()  # each field takes its name from the file
    # every polygon is drawn: the map now shows the file, not where it was
    expect(page.locator("path.leaflet-interactive[stroke='#7c3aed']")).to_have_count(9)
    ui.screenshot("import_preview_kml_samples.png")

    page.get_by_test_id("import-none").click()
    expect(page.get_by_test_id("import-submit")).to_be_disabled()
    for name in ("Building 41", "The Pentagon", "Relative Extruded"):
        page.get_by_role("checkbox", name=name).check()
    expect(page.get_by_test_id("import-submit")).to_have_text("Import 3 fields")
    page.get_by_test_id("import-submit").click()
    expect(page.get_by_test_id("field-notice")).to_contain_text("Imported 3 fields")
    for name in ("Building 41", "The Pentagon", "Relative Extruded"):
        expect(ui.field_item(name)).to_be_visible()
    expect(page.get_by_test_id("import-preview")).to_be_hidden()
    stored = sorted(server.api("GET", "/fields").json(), key=lambda f: f["name"])
    assert [f["name"] for f in stored] == ["Building 41", "Relative Extruded", "The Pentagon"]
    assert len(stored[2]["geometry"]["coordinates"]) == 2  # the Pentagon's courtyard: an exclusion zone


def test_polygons_that_cannot_be_fields_are_shown_but_not_offered(ui, page, server):
    """Virginia's counties (a Shapefile in UTM 17N): most are larger than a field may be."""
    ui.login("operator")
    page.get_by_test_id("import-toggle").click()
    page.get_by_test_id("import-file").set_input_files(str(KML_SAMPLES.with_name("vautm17n.zip")))
    expect(page.get_by_test_id("import-feature")).to_have_count(136)
    expect(page.get_by_test_id("import-format")).to_have_value("shapefile")
    frederick = page.get_by_test_id("import-preview").locator("li[data-index='0']")
    expect(frederick).to_contain_text("Frederick")
    expect(frederick.get_by_test_id("import-feature")).to_be_disabled()
    expect(frederick.get_by_test_id("import-problem")).to_contain_text("at most 100 km2")
    page.get_by_test_id("import-none").click()
    page.get_by_role("checkbox", name="Winchester").check()
    page.get_by_test_id("import-submit").click()
    expect(ui.field_item("Winchester")).to_contain_text("ha")
    assert [f["name"] for f in server.api("GET", "/fields").json()] == ["Winchester"]
