"""Fleet plans and fleet missions over the API, on SQLite and PostgreSQL: one field split among mowers,
one mission per region, acted on together or one at a time, and what they mowed counted once."""

from __future__ import annotations

import asyncio
from datetime import timedelta

import pytest
from sqlalchemy import func, select

from backend.db.models import (
    FleetMissionPart,
    FleetMissionRecord,
    FleetPlanPart,
    FleetPlanRecord,
    MissionRecord,
    TrackPoint,
)
from backend.db.types import utcnow
from backend.fleet.fleet_starts import dispatch_due, wall_delay
from protocol.geo import LocalFrame
from protocol.vehicle import VehicleProfile
from tests.support.records import FRAME, announce, rect

W, H = 60.0, 36.0


@pytest.fixture
def settings(settings):
    """Fleet missions are dispatched and commanded through the fleet service."""
    return settings.model_copy(update={"fleet_link": True})


def count(app, model) -> int:
    with app.state.session_factory() as db:
        return db.scalar(select(func.count()).select_from(model))


@pytest.fixture
def field_id(client, admin_headers) -> int:
    r = client.post("/api/v1/fields", json={"name": "lawn", "geometry": rect(W, H)}, headers=admin_headers)
    assert r.status_code == 201, r.text
    return r.json()["id"]


@pytest.fixture
def fleet_plan(client, admin_headers, app, field_id) -> dict:
    announce(app, "east")
    announce(app, "west")
    r = client.post(
        f"/api/v1/fields/{field_id}/fleet-plans", json={"mower_ids": ["east", "west"]}, headers=admin_headers
    )
    assert r.status_code == 201, r.text
    return r.json()


def test_a_field_is_split_into_one_planned_region_per_mower(client, admin_headers, field_id, fleet_plan):
    fp = fleet_plan
    assert fp["field_id"] == field_id
    assert sorted(p["mower_id"] for p in fp["plans"]) == ["east", "west"]
    assert [p["position"] for p in fp["plans"]] == [0, 1]
    # the makespan counts each region's start delay (what keeps the mowers apart)
    ends = [p["start_delay_s"] + p["est_duration_s"] for p in fp["plans"]]
    assert fp["makespan_s"] == pytest.approx(max(ends))
    assert min(p["start_delay_s"] for p in fp["plans"]) == 0.0
    assert 0 <= fp["predicted_missed_fraction"] < 0.1
    assert fp["safety_distance_m"] == 5.0
    assert fp["predicted_min_distance_m"] >= fp["safety_distance_m"]
    assert fp["predicted_closest_approach_m"] == fp["predicted_min_distance_m"]
    for part in fp["plans"]:
        plan = client.get(f"/api/v1/plans/{part['plan_id']}", headers=admin_headers).json()
        assert plan["field_id"] == field_id
        assert plan["params"]["mower_id"] == part["mower_id"]
        assert plan["stats"]["est_duration_s"] == pytest.approx(part["est_duration_s"])
        assert part["region"]["type"] in ("Polygon", "MultiPolygon")
        lon, lat = part["start"]
        assert abs(lon - 8.54) < 0.01 and abs(lat - 47.37) < 0.01
    assert client.get(f"/api/v1/fleet-plans/{fp['id']}", headers=admin_headers).json() == fp
    listed = client.get(f"/api/v1/fields/{field_id}/fleet-plans", headers=admin_headers).json()
    assert [f["id"] for f in listed] == [fp["id"]]


@pytest.mark.parametrize(
    ("body", "status", "why"),
    [
        ({"mower_ids": ["a"], "vehicle_profile_ids": [1]}, 422, "one way"),
        ({}, 422, "one way"),
        ({"mower_ids": ["a", "a"]}, 422, "twice"),
        ({"mower_ids": ["nobody"]}, 422, "no mower 'nobody'"),
        ({"mower_ids": ["blind"]}, 409, "has not announced its vehicle profile"),
        ({"vehicle_profile_ids": [99]}, 422, "no vehicle profile with id 99"),
        ({"mower_ids": ["a"], "margin_m": -1}, 422, "margin_m"),
        ({"mower_ids": ["a"], "safety_distance_m": -1}, 422, "safety_distance_m"),
        ({"mower_ids": ["a"], "safety_distance_m": 51}, 422, "safety_distance_m"),
        ({"mower_ids": [f"m{i}" for i in range(9)]}, 422, "mower_ids"),
    ],
)
def test_bad_fleet_plans_are_refused_and_nothing_is_stored(
    client, admin_headers, app, field_id, body, status, why
):
    announce(app, "a")
    announce(app, "blind", None)
    r = client.post(f"/api/v1/fields/{field_id}/fleet-plans", json=body, headers=admin_headers)
    assert r.status_code == status and why in r.text, r.text
    assert count(app, FleetPlanRecord) == 0
    r = client.post("/api/v1/fields/999/fleet-plans", json={"mower_ids": ["a"]}, headers=admin_headers)
    assert r.status_code == 404


def test_a_fleet_mission_cannot_start_with_a_mower_offline_and_stores_nothing(
    client, admin_headers, app, fleet_plan
):
    r = client.post("/api/v1/fleet-missions", json={"fleet_plan_id": fleet_plan["id"]}, headers=admin_headers)
    assert r.status_code == 409 and "offline" in r.json()["detail"], r.text
    assert count(app, FleetMissionRecord) == 0 and count(app, MissionRecord) == 0
    r = client.post("/api/v1/fleet-missions", json={"fleet_plan_id": 999}, headers=admin_headers)
    assert r.status_code == 422 and "no fleet plan with id 999" in r.text


def test_one_mission_per_region_aborted_one_at_a_time_or_all(client, admin_headers, fleet_plan):
    r = client.post(
        "/api/v1/fleet-missions",
        json={"fleet_plan_id": fleet_plan["id"], "dispatch": False},
        headers=admin_headers,
    )
    assert r.status_code == 201, r.text
    fm = r.json()
    assert [m["state"] for m in fm["missions"]] == ["pending", "pending"]
    assert [m["plan_id"] for m in fm["missions"]] == [p["plan_id"] for p in fleet_plan["plans"]]
    assert fm["covered_fraction"] == 0 and fm["makespan_s"] is None and not fm["finished"]
    assert fm["predicted_makespan_s"] == pytest.approx(fleet_plan["makespan_s"])
    # each one is an ordinary mission too
    first = fm["missions"][0]
    assert client.get(f"/api/v1/missions/{first['id']}", headers=admin_headers).json()["state"] == "pending"

    url = f"/api/v1/fleet-missions/{fm['id']}"
    r = client.post(f"{url}/abort", params={"mower_id": first["mower_id"]}, headers=admin_headers)
    assert r.status_code == 200, r.text
    assert [m["state"] for m in r.json()["missions"]] == ["aborted", "pending"]
    r = client.post(f"{url}/abort", headers=admin_headers)
    assert r.status_code == 200, r.text
    assert [m["state"] for m in r.json()["missions"]] == ["aborted", "aborted"] and r.json()["finished"]
    r = client.post(f"{url}/pause", headers=admin_headers)
    assert r.status_code == 409 and "can pause" in r.text
    r = client.post(f"{url}/pause", params={"mower_id": "nobody"}, headers=admin_headers)
    assert r.status_code == 422
    assert client.get("/api/v1/fleet-missions/999", headers=admin_headers).status_code == 404


def test_only_a_stopped_mission_is_handed_over_and_nothing_changes_when_refused(
    client, admin_headers, app, fleet_plan
):
    fm = _pending(client, admin_headers, fleet_plan)
    url = f"/api/v1/fleet-missions/{fm['id']}/reassign"
    a, b = (m["mower_id"] for m in fm["missions"])
    before = count(app, MissionRecord)
    for body, status, why in (
        ({"from_mower_id": a, "to_mower_id": b}, 409, "is pending"),
        ({"from_mower_id": a, "to_mower_id": a}, 422, "another mower"),
        ({"from_mower_id": "nobody", "to_mower_id": b}, 404, "no mission"),
        ({"from_mower_id": a}, 422, "to_mower_id"),
    ):
        r = client.post(url, json=body, headers=admin_headers)
        assert r.status_code == status and why in r.text, (body, r.text)
    # stopped, but the other mower's own region is not done: it cannot take more
    client.post(f"/api/v1/fleet-missions/{fm['id']}/abort", params={"mower_id": a}, headers=admin_headers)
    r = client.post(url, json={"from_mower_id": a, "to_mower_id": b}, headers=admin_headers)
    assert r.status_code == 409 and "only once its own region is completed" in r.text, r.text
    assert count(app, MissionRecord) == before
    assert (
        client.post(
            "/api/v1/fleet-missions/999/reassign",
            json={"from_mower_id": a, "to_mower_id": b},
            headers=admin_headers,
        ).status_code
        == 404
    )


def test_a_fleet_plan_for_profiles_needs_one_mower_per_region(client, admin_headers, app, field_id):
    r = client.post("/api/v1/vehicle-profiles", json=VehicleProfile(name="std").api(), headers=admin_headers)
    assert r.status_code == 201, r.text
    pid = r.json()["id"]
    r = client.post(
        f"/api/v1/fields/{field_id}/fleet-plans",
        json={"vehicle_profile_ids": [pid, pid]},
        headers=admin_headers,
    )
    assert r.status_code == 201, r.text
    fp = r.json()
    assert [p["vehicle_profile_id"] for p in fp["plans"]] == [pid, pid]
    assert all(p["mower_id"] is None for p in fp["plans"])
    announce(app, "a")
    announce(app, "b")
    for body, why in (
        ({"fleet_plan_id": fp["id"], "dispatch": False}, "give the mower of each region"),
        ({"fleet_plan_id": fp["id"], "mower_ids": ["a"], "dispatch": False}, "give one mower for each"),
        ({"fleet_plan_id": fp["id"], "mower_ids": ["a", "a"], "dispatch": False}, "twice"),
    ):
        r = client.post("/api/v1/fleet-missions", json=body, headers=admin_headers)
        assert r.status_code == 422 and why in r.text, r.text
    r = client.post(
        "/api/v1/fleet-missions",
        json={"fleet_plan_id": fp["id"], "mower_ids": ["b", "a"], "dispatch": False},
        headers=admin_headers,
    )
    assert r.status_code == 201, r.text
    assert [m["mower_id"] for m in r.json()["missions"]] == ["b", "a"]


def _drive(app, field: LocalFrame, mission_id: int, mower_id: str, y: float) -> None:
    """A track along y, cutting, over the whole width of the field, stored as ingest stores it: x and y
    in the field's own frame."""
    with app.state.session_factory() as db:
        for i, east in enumerate(range(0, int(W) + 1)):
            lon, lat = FRAME.to_wgs84(float(east), y)
            x, y_ = field.to_local(lon, lat)
            db.add(
                TrackPoint(
                    mower_id=mower_id,
                    mission_id=mission_id,
                    boot="b1",
                    seq=i,
                    t=float(i),
                    lon=lon,
                    lat=lat,
                    x=float(x),
                    y=float(y_),
                    heading_deg=90.0,
                    speed_mps=1.5,
                    fix_quality=4,
                    cutting=True,
                )
            )
        db.commit()


def _pending(client, admin_headers, fleet_plan: dict) -> dict:
    """A fleet mission of the plan, its missions created and left pending."""
    r = client.post(
        "/api/v1/fleet-missions",
        json={"fleet_plan_id": fleet_plan["id"], "dispatch": False},
        headers=admin_headers,
    )
    assert r.status_code == 201, r.text
    return r.json()


def test_what_the_missions_mowed_is_counted_once(client, admin_headers, app, fleet_plan):
    fm = _pending(client, admin_headers, fleet_plan)
    a, b = fm["missions"]
    origin = client.get(f"/api/v1/fields/{fleet_plan['field_id']}", headers=admin_headers).json()["origin"]
    frame = LocalFrame(*origin)
    _drive(app, frame, a["id"], a["mower_id"], 10.0)
    _drive(app, frame, b["id"], b["mower_id"], 10.5)  # overlaps the first by 0.7 of its 1.2 m
    got = client.get(f"/api/v1/fleet-missions/{fm['id']}", headers=admin_headers).json()
    one = W * 1.2 / (W * H)
    each = [m["covered_fraction"] for m in got["missions"]]
    assert each == pytest.approx([one, one], rel=0.03)
    assert got["covered_fraction"] == pytest.approx(W * 1.7 / (W * H), rel=0.03)


class Dispatches:
    """What the delayed starts ask of the fleet service: the missions it was told to dispatch."""

    def __init__(self) -> None:
        self.sent: list[int] = []

    async def dispatch(self, mission_id: int, user: str) -> None:
        self.sent.append(mission_id)


@pytest.fixture
def own_delayed_starts(monkeypatch):
    """The backend's own loop of delayed starts left out, so that the test alone sends what is due."""

    async def idle(*_args) -> None:
        await asyncio.Event().wait()

    monkeypatch.setattr("backend.app.delayed_starts_loop", idle)


def test_a_waiting_mission_is_dispatched_once_when_due_from_what_the_database_holds(
    own_delayed_starts, client, admin_headers, app, fleet_plan
):
    fm = _pending(client, admin_headers, fleet_plan)
    a, b = fm["missions"]
    now = utcnow()
    with app.state.session_factory() as db:
        parts = {p.mission_id: p for p in db.scalars(select(FleetMissionPart))}
        parts[a["id"]].dispatch_at = now - timedelta(seconds=1)  # due
        parts[b["id"]].dispatch_at = now + timedelta(hours=1)  # waits
        db.commit()
    got = client.get(f"/api/v1/fleet-missions/{fm['id']}", headers=admin_headers).json()
    assert [m["dispatch_at"] is not None for m in got["missions"]] == [
        True,
        True,
    ]  # the operator sees both wait
    # a fresh loop (a restarted backend) finds them in the database
    fleet = Dispatches()
    assert asyncio.run(dispatch_due(app.state.session_factory, fleet)) == 1
    assert fleet.sent == [a["id"]]
    assert asyncio.run(dispatch_due(app.state.session_factory, fleet)) == 0  # sent once only
    got = client.get(f"/api/v1/fleet-missions/{fm['id']}", headers=admin_headers).json()
    assert [m["dispatch_at"] is None for m in got["missions"]] == [True, False]
    # aborted by hand while it waits: it is never sent
    client.post(
        f"/api/v1/fleet-missions/{fm['id']}/abort", params={"mower_id": b["mower_id"]}, headers=admin_headers
    )
    with app.state.session_factory() as db:
        db.get_one(FleetMissionPart, parts[b["id"]].id).dispatch_at = now - timedelta(seconds=1)
        db.commit()
    assert asyncio.run(dispatch_due(app.state.session_factory, fleet)) == 0
    assert fleet.sent == [a["id"]]


def test_a_start_delay_waits_at_the_latest_twice_as_many_real_seconds():
    assert wall_delay(100.0) == timedelta(seconds=200)
    assert wall_delay(-5.0) == timedelta(0)


def test_a_waiting_mission_goes_when_the_first_mower_is_as_far_through_its_plan_as_its_delay(
    own_delayed_starts, client, admin_headers, app, fleet_plan
):
    fm = _pending(client, admin_headers, fleet_plan)
    a, b = fm["missions"]
    planned = next(p["est_duration_s"] for p in fleet_plan["plans"] if p["plan_id"] == a["plan_id"])
    with app.state.session_factory() as db:
        parts = {p.mission_id: p for p in db.scalars(select(FleetMissionPart))}
        parts[b["id"]].dispatch_at = utcnow() + timedelta(hours=1)  # the backend's clock: not yet
        plan_part = db.scalars(
            select(FleetPlanPart).where(FleetPlanPart.position == parts[b["id"]].position)
        ).one()
        plan_part.start_delay_s = 0.4 * planned
        first = db.get_one(MissionRecord, a["id"])
        first.state, first.started_at, first.progress = "running", utcnow(), 0.39
        db.commit()
    fleet = Dispatches()
    # the first mower is slower than forecast, however long that takes in real time: b still waits
    assert asyncio.run(dispatch_due(app.state.session_factory, fleet)) == 0
    with app.state.session_factory() as db:
        db.get_one(MissionRecord, a["id"]).progress = 0.41
        db.commit()
    assert asyncio.run(dispatch_due(app.state.session_factory, fleet)) == 1
    assert fleet.sent == [b["id"]]


def test_a_field_lists_its_fleet_missions_newest_first_for_a_viewer(
    client, admin_headers, make_user, fleet_plan
):
    """What a screen opened later finds again: the fleet missions of a field, each mower's state."""
    made = []
    for _ in range(2):
        r = client.post(
            "/api/v1/fleet-missions",
            json={"fleet_plan_id": fleet_plan["id"], "dispatch": False},
            headers=admin_headers,
        )
        assert r.status_code == 201, r.text
        made.append(r.json())
    client.post(f"/api/v1/fleet-missions/{made[0]['id']}/abort", headers=admin_headers).raise_for_status()
    other = client.post(
        "/api/v1/fields", json={"name": "other", "geometry": rect(W, H)}, headers=admin_headers
    )
    viewer = make_user("watcher", "viewer")

    field_id = fleet_plan["field_id"]
    r = client.get("/api/v1/fleet-missions", params={"field_id": field_id}, headers=viewer)
    assert r.status_code == 200, r.text
    listed = r.json()
    assert [f["id"] for f in listed] == [made[1]["id"], made[0]["id"]]
    assert [f["finished"] for f in listed] == [False, True]
    assert all(f["field_id"] == field_id and f["fleet_plan_id"] == fleet_plan["id"] for f in listed)
    assert [(m["mower_id"], m["state"]) for m in listed[1]["missions"]] == [
        (m["mower_id"], "aborted") for m in made[0]["missions"]
    ]
    assert [m["id"] for m in listed[0]["missions"]] == [m["id"] for m in made[1]["missions"]]

    r = client.get("/api/v1/fleet-missions", params={"field_id": other.json()["id"]}, headers=viewer)
    assert r.json() == []
    r = client.get("/api/v1/fleet-missions", params={"limit": 1}, headers=viewer)
    assert [f["id"] for f in r.json()] == [made[1]["id"]]
    assert client.get("/api/v1/fleet-missions", params={"field_id": 999}, headers=viewer).status_code == 404
    assert client.get("/api/v1/fleet-missions", params={"field_id": 0}, headers=viewer).status_code == 422
