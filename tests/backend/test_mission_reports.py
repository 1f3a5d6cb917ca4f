"""Mission reports and exports, and the history's filters, through the API on SQLite and PostgreSQL.

The mission's track, transitions and alerts are stored through the database models, as ingest stores them:
a 40 m swath, a 10 m turn across without cutting, 5 s standing still, and a 40 m swath back, at 1 m/s.
"""

from __future__ import annotations

import csv
import io
from datetime import UTC, datetime, timedelta

import pytest
from defusedxml import ElementTree
from sqlalchemy import create_engine
from sqlalchemy.orm import Session

from backend.db.models import (
    Alert,
    FieldRecord,
    MissionRecord,
    MissionTransition,
    MowerRecord,
    PlanRecord,
    TrackPoint,
)
from backend.fields.frames import frame_of

KML = "{http://www.opengis.net/kml/2.2}"
T0 = datetime(2026, 5, 1, 8, 0, tzinfo=UTC)
LON0, LAT0 = 8.5417, 47.3769


@pytest.fixture
def settings(settings):
    """The track, coverage and report routes answer with the fleet service running."""
    return settings.model_copy(update={"fleet_link": True})


def _field(client, headers, name: str, lon0: float = LON0) -> int:
    d = 0.0008  # about 60 m east-west, 90 m north-south
    ring = [[lon0, LAT0], [lon0 + d, LAT0], [lon0 + d, LAT0 + d], [lon0, LAT0 + d], [lon0, LAT0]]
    r = client.post(
        "/api/v1/fields",
        json={"name": name, "geometry": {"type": "Polygon", "coordinates": [ring]}},
        headers=headers,
    )
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _track(frame, x0: float, y0: float) -> list[tuple[float, float, bool]]:
    """(x, y, cutting) once a second: swath east, turn north, stand, swath west."""
    pts = [(x0 + i, y0, True) for i in range(41)]
    pts += [(x0 + 40, y0 + i, False) for i in range(1, 11)]
    pts += [(x0 + 40, y0 + 10, False)] * 4  # with the step onto the next swath: 5 s without moving
    pts += [(x0 + 40 - i, y0 + 10, True) for i in range(41)]
    return pts


def _store_mission(url: str, field_id: int, mower_id: str, created: datetime, with_track: bool = True) -> int:
    engine = create_engine(url)
    with Session(engine) as db:
        field = db.get(FieldRecord, field_id)
        if db.get(MowerRecord, mower_id) is None:
            db.add(MowerRecord(id=mower_id, name=f"Mower {mower_id}", approved=True))
        plan = PlanRecord(
            field_id=field_id, params={"cut_width_m": 1.0}, stats={}, geojson_local={}, created_by="admin"
        )
        db.add(plan)
        db.flush()
        m = MissionRecord(
            plan_id=plan.id,
            mower_id=mower_id,
            state="completed",
            reason="plan finished",
            created_by="admin",
            created_at=created,
            started_at=created + timedelta(seconds=10),
            ended_at=created + timedelta(seconds=130),
            covered_fraction=0.02,
        )
        db.add(m)
        db.flush()
        steps = [
            ("", "pending", "admin", "created", 0),
            ("pending", "dispatched", "admin", "accepted by the mower", 5),
            ("dispatched", "running", mower_id, "", 10),
            ("running", "paused", mower_id, "", 60),
            ("paused", "running", "admin", "resumed", 80),
            ("running", "completed", mower_id, "plan finished", 130),
        ]
        for a, b, by, why, s in steps:
            db.add(
                MissionTransition(
                    mission_id=m.id,
                    from_state=a,
                    to_state=b,
                    by=by,
                    reason=why,
                    at=created + timedelta(seconds=s),
                )
            )
        db.add(
            Alert(
                mower_id=mower_id,
                mission_id=m.id,
                code="obstacle",
                message="radar: object 2.1 m ahead",
                at=created + timedelta(seconds=59),
            )
        )
        if with_track:
            frame = frame_of(field.origin_lon, field.origin_lat)
            x0, y0 = frame.to_local(LON0, LAT0)
            for i, (x, y, cut) in enumerate(_track(frame, float(x0) + 5, float(y0) + 5)):
                lon, lat = frame.to_wgs84(x, y)
                db.add(
                    TrackPoint(
                        mower_id=mower_id,
                        mission_id=m.id,
                        boot="b1",
                        seq=i,
                        t=1_777_000_000.0 + i,
                        lon=float(lon),
                        lat=float(lat),
                        x=x,
                        y=y,
                        heading_deg=0.0,
                        speed_mps=1.0,
                        fix_quality=4,
                        cutting=cut,
                        battery_pct=60.0 - 0.02 * i,  # the power model's levels: 1.9 % of the pack used
                        fuel_pct=90.0 - 0.005 * i,  # and 0.475 % of the tank
                    )
                )
        db.commit()
        mission_id = m.id
    engine.dispose()
    return mission_id


@pytest.fixture
def mission(client, admin_headers, settings) -> int:
    field_id = _field(client, admin_headers, "North meadow")
    return _store_mission(settings.database_url, field_id, "m1", T0)


def test_report_figures_and_stops(client, admin_headers, mission):
    r = client.get(f"/api/v1/missions/{mission}/report", headers=admin_headers)
    assert r.status_code == 200, r.text
    rep = r.json()
    assert rep["mowing_distance_m"] == pytest.approx(80.0, abs=0.1)
    assert rep["mowing_time_s"] == pytest.approx(80.0)
    assert rep["not_mowing_distance_m"] == pytest.approx(10.0, abs=0.1)
    assert rep["not_mowing_time_s"] == pytest.approx(15.0)
    assert rep["stationary_time_s"] == pytest.approx(5.0)
    assert rep["duration_s"] == pytest.approx(120.0)
    # two 40 m swaths 1 m wide with their round ends, 10 m apart: 80 m² and the caps
    assert 80.0 < rep["mowed_area_m2"] < 83.0
    assert rep["missed_area_m2"] == pytest.approx(rep["field_area_m2"] - rep["mowed_area_m2"])
    assert rep["covered_fraction"] == pytest.approx(rep["mowed_area_m2"] / rep["field_area_m2"])
    assert rep["area_per_hour_m2"] == pytest.approx(rep["mowed_area_m2"] * 30.0)
    assert rep["field_name"] == "North meadow"
    stops = rep["stops"]
    assert [s["state"] for s in stops] == ["paused"]
    assert stops[0]["duration_s"] == pytest.approx(20.0)
    assert "obstacle" in stops[0]["reason"] and "2.1 m ahead" in stops[0]["reason"]
    assert [a["code"] for a in rep["alerts"]] == ["obstacle"]
    energy = rep["energy"]
    assert energy["unit"] == "%"
    assert energy["battery_start_pct"] == pytest.approx(60.0) and energy["battery_used_pct"] == pytest.approx(
        1.9
    )
    assert energy["fuel_start_pct"] == pytest.approx(90.0) and energy["fuel_used_pct"] == pytest.approx(0.475)


def test_a_mission_without_stored_levels_reports_no_energy(client, admin_headers, settings):
    field_id = _field(client, admin_headers, "Bare")
    mission_id = _store_mission(settings.database_url, field_id, "m9", T0, with_track=False)
    rep = client.get(f"/api/v1/missions/{mission_id}/report", headers=admin_headers).json()
    assert rep["energy"] is None
    csv_text = client.get(f"/api/v1/missions/{mission_id}/report?format=csv", headers=admin_headers).text
    assert "energy,fuel_used_pct,,not recorded" in csv_text


def test_the_missed_area_is_the_field_less_what_was_mowed(client, admin_headers, mission):
    from shapely.geometry import shape

    mowed = client.get(f"/api/v1/missions/{mission}/coverage", headers=admin_headers).json()
    r = client.get(f"/api/v1/missions/{mission}/coverage?part=missed", headers=admin_headers)
    assert r.status_code == 200, r.text
    missed = r.json()
    props = missed["properties"]
    assert props["part"] == "missed"
    assert props["area_m2"] == pytest.approx(props["field_area_m2"] - props["mowed_area_m2"], rel=0.01)
    a, b = shape(mowed["geometry"]), shape(missed["geometry"])
    assert a.intersection(b).area < 0.01 * a.area  # what was mowed is not drawn as missed
    assert a.union(b).area == pytest.approx(a.area + b.area, rel=0.01)
    r = client.get(f"/api/v1/missions/{mission}/coverage?part=missed&format=kml", headers=admin_headers)
    assert r.status_code == 200 and _kml_coords(r.text)
    r = client.get(f"/api/v1/missions/{mission}/coverage?part=cut", headers=admin_headers)
    assert r.status_code == 422


def test_report_csv(client, admin_headers, mission):
    r = client.get(f"/api/v1/missions/{mission}/report?format=csv", headers=admin_headers)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0] == ["section", "name", "value", "detail"]
    figures = {name: value for section, name, value, _ in rows[1:] if section == "figure"}
    assert float(figures["mowing_distance_m"]) == pytest.approx(80.0, abs=0.1)
    assert figures["state"] == "completed"
    stops = [row for row in rows if row[0] == "stop"]
    assert len(stops) == 1 and stops[0][1] == "paused" and "obstacle" in stops[0][3]
    energy = {name: value for section, name, value, _ in rows[1:] if section == "energy"}
    assert float(energy["battery_used_pct"]) == pytest.approx(1.9)
    assert float(energy["fuel_used_pct"]) == pytest.approx(0.475)
    assert (
        client.get(f"/api/v1/missions/{mission}/report?format=pdf", headers=admin_headers).status_code == 422
    )


def _kml_coords(text: str) -> list[list[tuple[float, float]]]:
    root = ElementTree.fromstring(text.encode())
    return [
        [tuple(float(v) for v in p.split(",")) for p in c.text.split()]
        for c in root.iter(f"{KML}coordinates")
    ]


def test_track_and_coverage_as_kml(client, admin_headers, mission):
    fc = client.get(f"/api/v1/missions/{mission}/track", headers=admin_headers).json()
    r = client.get(f"/api/v1/missions/{mission}/track?format=kml", headers=admin_headers)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("application/vnd.google-earth.kml+xml")
    lines = _kml_coords(r.text)
    assert len(lines) == len(fc["features"]) >= 3
    for line, feat in zip(lines, fc["features"], strict=True):
        want = feat["geometry"]["coordinates"]
        assert [v for p in line for v in p] == pytest.approx([v for p in want for v in p], abs=1e-8)

    r = client.get(f"/api/v1/missions/{mission}/coverage?format=kml", headers=admin_headers)
    assert r.status_code == 200, r.text
    rings = _kml_coords(r.text)
    assert rings, "the mowed area has outlines"
    lon_min = min(p[0] for ring in rings for p in ring)
    assert LON0 < lon_min < LON0 + 0.0002  # the swaths begin 5 m inside the field's west edge
    assert (
        client.get(f"/api/v1/missions/{mission}/track?format=shp", headers=admin_headers).status_code == 422
    )


def test_report_of_unknown_mission(client, admin_headers):
    assert client.get("/api/v1/missions/999/report", headers=admin_headers).status_code == 404


def test_history_filters(client, admin_headers, settings):
    a = _field(client, admin_headers, "A")
    b = _field(client, admin_headers, "B", lon0=LON0 + 0.01)
    m1 = _store_mission(settings.database_url, a, "m1", T0, with_track=False)
    m2 = _store_mission(settings.database_url, b, "m2", T0 + timedelta(days=31), with_track=False)
    m3 = _store_mission(settings.database_url, a, "m2", T0 + timedelta(days=62), with_track=False)

    def ids(**params) -> list[int]:
        r = client.get("/api/v1/missions", params=params, headers=admin_headers)
        assert r.status_code == 200, r.text
        return sorted(m["id"] for m in r.json())

    assert ids() == [m1, m2, m3]
    assert ids(field_id=a) == [m1, m3]
    assert ids(mower_id="m2") == [m2, m3]
    assert ids(field_id=a, mower_id="m2") == [m3]
    assert ids(since="2026-05-15T00:00:00Z") == [m2, m3]
    assert ids(since="2026-05-15", until="2026-06-15T00:00:00+02:00") == [m2]
    assert ids(until="2026-05-01T08:00:00") == []  # until is exclusive; no zone means UTC

    def refused(**params) -> str:
        r = client.get("/api/v1/missions", params=params, headers=admin_headers)
        assert r.status_code == 422, r.text
        return r.text

    assert "since" in refused(since="yesterday")
    assert "must be before" in refused(since="2026-06-01", until="2026-05-01")
    assert "no field with id 9999" in refused(field_id=9999)
    assert "no mower 'nobody'" in refused(mower_id="nobody")


def test_a_gap_in_the_record_and_an_agent_restart_are_not_driving():
    from types import SimpleNamespace

    from backend.fleet.report import MAX_STEP_S, track_figures

    def pt(x: float, t: float, boot: str = "b1") -> SimpleNamespace:
        return SimpleNamespace(lon=0.0, lat=0.0, x=x, y=0.0, cutting=True, at_s=t, boot=boot)

    rows = [
        pt(0, 0),
        pt(1, 1),
        pt(50, 1 + MAX_STEP_S + 5),
        pt(51, 2 + MAX_STEP_S + 5),
        pt(90, 0, "b2"),
        pt(91, 1, "b2"),
    ]
    f = track_figures(rows, frame_of(8.5, 47.3))
    assert f.mowing_distance_m == pytest.approx(3.0)
    assert f.mowing_time_s == pytest.approx(3.0)
    assert f.gap_time_s == pytest.approx(MAX_STEP_S + 5)
    assert f.not_mowing_distance_m == 0.0
