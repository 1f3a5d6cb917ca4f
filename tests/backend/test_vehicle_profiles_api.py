"""Vehicle profiles over the API: named profiles, plans made for a vehicle, and missions a mower cannot
drive refused before anything is stored."""

import pytest
from sqlalchemy import func, select

from backend.db.models import MissionRecord
from protocol.vehicle import VehicleProfile, box
from tests.support.records import announce, rect

VEHICLE_KEYS = {
    "cut_width_m",
    "min_turn_radius_m",
    "cutter_offset_m",
    "wheelbase_m",
    "track_m",
    "footprint",
    "max_speed_mps",
    "max_reverse_speed_mps",
    "deck_height_cm",
}


@pytest.fixture
def settings(settings):
    """The mowers' endpoints answer from the fleet service."""
    return settings.model_copy(update={"fleet_link": True})


def missions_stored(app) -> int:
    with app.state.session_factory() as db:
        return db.scalar(select(func.count()).select_from(MissionRecord))


@pytest.fixture
def field_id(client, admin_headers) -> int:
    r = client.post("/api/v1/fields", json={"name": "lawn", "geometry": rect(40, 30)}, headers=admin_headers)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_admins_keep_named_profiles_and_inconsistent_ones_are_refused(client, admin_headers, make_user):
    operator = make_user("op", "operator")
    body = VehicleProfile(name="big deck", cut_width_m=2.4).api()
    assert client.post("/api/v1/vehicle-profiles", json=body, headers=operator).status_code == 403
    r = client.post("/api/v1/vehicle-profiles", json=body, headers=admin_headers)
    assert r.status_code == 201, r.text
    pid = r.json()["id"]
    assert client.post("/api/v1/vehicle-profiles", json=body, headers=admin_headers).status_code == 409

    tight = {**body, "name": "tight", "min_turn_radius_m": 1.5}  # 1.6 m wheelbase at 30 deg: 2.77 m
    r = client.post("/api/v1/vehicle-profiles", json=tight, headers=admin_headers)
    assert r.status_code == 422 and "tighter than the steering allows" in r.text
    no_wheel = {**body, "name": "no wheel", "footprint": box(0.5, 2.0, 1.2).model_dump()}
    r = client.post("/api/v1/vehicle-profiles", json=no_wheel, headers=admin_headers)
    assert r.status_code == 422 and "wheel" in r.text

    r = client.put(
        f"/api/v1/vehicle-profiles/{pid}", json={**body, "max_speed_mps": 2.0}, headers=admin_headers
    )
    assert r.status_code == 200 and r.json()["vehicle"]["max_speed_mps"] == 2.0
    listed = client.get("/api/v1/vehicle-profiles", headers=operator).json()
    assert [p["name"] for p in listed] == ["big deck"]
    assert client.delete(f"/api/v1/vehicle-profiles/{pid}", headers=admin_headers).status_code == 204
    assert client.get(f"/api/v1/vehicle-profiles/{pid}", headers=admin_headers).status_code == 404


def test_a_plan_made_for_a_mower_keeps_its_whole_body_in_the_field(client, admin_headers, app, field_id):
    announce(app, "sim-1", VehicleProfile())
    mower = client.get("/api/v1/mowers/sim-1", headers=admin_headers).json()
    assert set(mower["vehicle"]) >= VEHICLE_KEYS
    assert mower["vehicle"]["footprint"]["type"] == "Polygon" and mower["vehicle"]["deck_height_cm"] == [
        8,
        30,
    ]

    r = client.post(f"/api/v1/fields/{field_id}/plans", json={"mower_id": "sim-1"}, headers=admin_headers)
    assert r.status_code == 201, r.text
    plan = r.json()
    assert plan["params"]["vehicle"]["cut_width_m"] == 1.2 and plan["params"]["reference_offset_m"] == 0.8
    stats = plan["stats"]
    assert stats["cut_width_m"] == 1.2 and stats["violations"] == 0 and stats["body_clearance_m"] >= 0
    assert stats["constraints"]["footprint_violations"] == 0
    assert all({"area_m2", "reason"} <= set(u) for u in stats["unmowed_regions"])

    r = client.post(
        "/api/v1/missions", json={"plan_id": plan["id"], "mower_id": "sim-1"}, headers=admin_headers
    )
    assert r.status_code == 201, r.text


def test_plans_for_an_unknown_vehicle_or_two_vehicles_at_once_are_refused(
    client, admin_headers, app, field_id
):
    announce(app, "new-1", None)
    url = f"/api/v1/fields/{field_id}/plans"
    r = client.post(url, json={"mower_id": "new-1"}, headers=admin_headers)
    assert r.status_code == 409 and "has not announced its vehicle profile" in r.json()["detail"]
    r = client.post(url, json={"vehicle_profile_id": 99}, headers=admin_headers)
    assert r.status_code == 422 and "no vehicle profile with id 99" in r.json()["detail"]
    r = client.post(
        url, json={"mower_id": "new-1", "cut_width_m": 1.2, "min_turn_radius_m": 3}, headers=admin_headers
    )
    assert r.status_code == 422 and "one way" in r.text
    r = client.post(url, json={"cut_width_m": 1.2}, headers=admin_headers)
    assert r.status_code == 422 and "one way" in r.text


@pytest.mark.parametrize(
    ("vehicle", "why"),
    [
        (VehicleProfile(cut_width_m=2.4), "deck cuts 2.4 m"),
        (VehicleProfile(wheelbase_m=2.4, footprint=box(-0.35, 2.8, 0.8)), "radius"),
        (VehicleProfile(footprint=box(-0.5, 2.2, 1.4)), "body does not fit"),
    ],
    ids=["other deck", "tighter turn", "wider body"],
)
def test_a_mission_the_mower_cannot_drive_is_refused_and_nothing_is_stored(
    client, admin_headers, app, field_id, vehicle, why
):
    announce(app, "other", vehicle)
    r = client.post(
        f"/api/v1/fields/{field_id}/plans",
        json={"cut_width_m": 1.2, "min_turn_radius_m": 2.77},
        headers=admin_headers,
    )
    assert r.status_code == 201, r.text
    plan_id = r.json()["id"]
    r = client.post("/api/v1/missions", json={"plan_id": plan_id, "mower_id": "other"}, headers=admin_headers)
    assert r.status_code == 409 and why in r.json()["detail"], r.text
    assert missions_stored(app) == 0
    assert client.get("/api/v1/missions", headers=admin_headers).json() == []

    fits = client.get(f"/api/v1/plans/{plan_id}/mowers", headers=admin_headers).json()
    assert fits == [
        {"mower_id": "other", "can_drive": False, "reasons": fits[0]["reasons"], "vehicle_known": True}
    ]
    assert why in fits[0]["reasons"][0]
