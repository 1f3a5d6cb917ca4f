"""Schedules: the REST API, and the scheduler driven by a controllable clock against the real database
(SQLite and PostgreSQL): due and not due, the allowed window, and no occurrence run twice by a restarted
backend or by two backends at once.

The fleet is reduced to what the scheduler asks of it (who is online, the battery, dispatch); dispatch
itself is tested against real agents elsewhere, and the schedule's whole path in the browser test.
"""

from __future__ import annotations

import asyncio
from datetime import UTC, datetime, timedelta
from zoneinfo import ZoneInfo

import pytest
from sqlalchemy import func, select

from backend.db.models import MissionRecord, MowerRecord, PlanRecord, ScheduleRun
from backend.db.session import make_engine, make_session_factory
from backend.fleet.scheduler import Scheduler
from protocol.geo import LocalFrame
from protocol.vehicle import VehicleProfile

ZURICH = ZoneInfo("Europe/Zurich")
MONDAY = datetime(2026, 6, 1, tzinfo=ZURICH).date()  # a Monday, summer time (UTC+2)
FRAME = LocalFrame(8.54, 47.37)


def local(day_offset: int, hh: int, mm: int, ss: int = 0) -> datetime:
    """A moment on the Monday (+ days), Zurich time, as UTC."""
    d = MONDAY + timedelta(days=day_offset)
    return datetime(d.year, d.month, d.day, hh, mm, ss, tzinfo=ZURICH).astimezone(UTC)


class Clock:
    def __init__(self, now: datetime) -> None:
        self.now = now

    def __call__(self) -> datetime:
        return self.now


class Fleet:
    """Who is online with what battery; dispatch marks the mission dispatched, as the fleet service does."""

    def __init__(self, sf, battery: dict[str, float]) -> None:
        self.sf = sf
        self.battery = battery
        self.dispatched: list[int] = []

    def is_online(self, mower_id: str) -> bool:
        return mower_id in self.battery

    def telemetry_of(self, mower_id: str):
        return {"power": {"battery_pct": self.battery[mower_id]}} if mower_id in self.battery else None

    async def dispatch(self, mission_id: int, user: str) -> None:
        await asyncio.sleep(0.05)  # the mower's answer takes a moment: a second backend gets its turn
        self.dispatched.append(mission_id)
        with self.sf() as db:
            db.get(MissionRecord, mission_id).state = "dispatched"
            db.commit()


@pytest.fixture
def sf(settings):
    engine = make_engine(settings.database_url)
    yield make_session_factory(engine)
    engine.dispose()


def rect(w: float, h: float) -> dict:
    ring = FRAME.coords_to_wgs84([(0, 0), (w, 0), (w, h), (0, h), (0, 0)])
    return {"type": "Polygon", "coordinates": [[list(p) for p in ring]]}


@pytest.fixture
def field_id(client, admin_headers) -> int:
    r = client.post("/api/v1/fields", json={"name": "lawn", "geometry": rect(40, 30)}, headers=admin_headers)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def stored_plan(sf, field_id: int, est_duration_s: float = 3600.0) -> int:
    with sf() as db:
        plan = PlanRecord(
            field_id=field_id,
            params={"cut_width_m": 1.0, "min_turn_radius_m": 1.0},
            stats={"est_duration_s": est_duration_s},
            geojson_local={"type": "FeatureCollection", "features": []},
            created_by="admin",
        )
        db.add(plan)
        for mid in ("m1", "m2"):
            db.add(MowerRecord(id=mid, name=mid, approved=True))
        db.commit()
        return plan.id


def schedule(client, headers, field_id: int, plan_id: int, created: datetime, **extra) -> int:
    body = {
        "name": "Monday morning",
        "field_id": field_id,
        "plan_id": plan_id,
        "days": ["mon"],
        "start_time": "07:00",
        "not_before": "07:00",
        "not_after": "20:00",
        "timezone": "Europe/Zurich",
        **extra,
    }
    r = client.post("/api/v1/schedules", json=body, headers=headers)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    backdate(client, sid, created)
    return sid


def backdate(client, schedule_id: int, when: datetime) -> None:
    """The schedule as if saved at `when` (occurrences before it do not count)."""
    from backend.db.models import ScheduleRecord

    with client.app.state.session_factory() as db:
        s = db.get(ScheduleRecord, schedule_id)
        s.created_at = s.updated_at = when
        db.commit()


def runs(sf, schedule_id: int) -> list[ScheduleRun]:
    with sf() as db:
        q = select(ScheduleRun).where(ScheduleRun.schedule_id == schedule_id).order_by(ScheduleRun.occurrence)
        return list(db.scalars(q))


def missions(sf) -> int:
    with sf() as db:
        return db.scalar(select(func.count()).select_from(MissionRecord))


def test_crud_and_refusals(client, admin_headers, make_user, sf, field_id):
    plan_id = stored_plan(sf, field_id)
    viewer = make_user("viewer1", "viewer")
    sid = schedule(client, admin_headers, field_id, plan_id, datetime.now(UTC), days=["mon", "thu"])
    listed = client.get("/api/v1/schedules", headers=viewer).json()
    assert [s["id"] for s in listed] == [sid]
    assert listed[0]["days"] == ["mon", "thu"] and listed[0]["last_result"] is None
    nxt = datetime.fromisoformat(listed[0]["next_start"]).astimezone(ZURICH)
    assert (nxt.strftime("%a"), nxt.hour, nxt.minute) in {("Mon", 7, 0), ("Thu", 7, 0)}

    base = {"name": "x", "field_id": field_id, "days": ["mon"], "start_time": "07:00"}
    bad = [
        ({**base, "plan_id": plan_id, "timezone": "Mars/Olympus"}, "unknown time zone 'Mars/Olympus'"),
        ({**base}, "either plan_id"),
        ({**base, "plan_id": plan_id, "vehicle_profile_id": 1}, "either plan_id"),
        ({**base, "plan_id": plan_id, "not_after": "06:00"}, "must be before not_after 06:00"),
        ({**base, "plan_id": plan_id, "not_before": "08:00"}, "is before not_before 08:00"),
        ({**base, "plan_id": plan_id, "days": ["mon", "mon"]}, "each day at most once"),
        ({**base, "plan_id": plan_id, "start_time": "7h"}, "start_time"),
        ({**base, "plan_id": 999999}, "no plan with id 999999"),
        ({**base, "plan_id": plan_id, "field_id": 999999}, "no field with id 999999"),
    ]
    for body, words in bad:
        r = client.post("/api/v1/schedules", json=body, headers=admin_headers)
        assert r.status_code == 422 and words in r.text, (body, r.text)

    r = client.put(
        f"/api/v1/schedules/{sid}",
        json={**base, "plan_id": plan_id, "start_time": "09:30", "enabled": False},
        headers=admin_headers,
    )
    assert r.status_code == 200 and r.json()["start_time"] == "09:30" and r.json()["next_start"] is None
    assert client.delete(f"/api/v1/schedules/{sid}", headers=viewer).status_code == 403
    assert client.delete(f"/api/v1/schedules/{sid}", headers=admin_headers).status_code == 204
    assert client.get(f"/api/v1/schedules/{sid}", headers=admin_headers).status_code == 404


def test_runs_when_due_and_not_before_or_on_other_days(client, admin_headers, sf, field_id):
    plan_id = stored_plan(sf, field_id)
    sid = schedule(client, admin_headers, field_id, plan_id, local(-1, 12, 0))
    clock = Clock(local(0, 6, 59, 59))
    fleet = Fleet(sf, {"m1": 90.0})
    scheduler = Scheduler(sf, fleet, clock)
    assert asyncio.run(scheduler.tick()) == [] and missions(sf) == 0
    clock.now = local(1, 7, 0, 30)  # Tuesday: not a day of the schedule
    assert asyncio.run(scheduler.tick()) == [] and missions(sf) == 0
    clock.now = local(0, 7, 0, 1)
    assert len(asyncio.run(scheduler.tick())) == 1
    [run] = runs(sf, sid)
    assert run.status == "started" and run.mower_id == "m1"
    assert run.reason == f"mission {run.mission_id} started on m1"
    assert fleet.dispatched == [run.mission_id]
    with sf() as db:
        m = db.get(MissionRecord, run.mission_id)
        assert (m.plan_id, m.created_by) == (plan_id, "scheduler")
    shown = client.get(f"/api/v1/schedules/{sid}", headers=admin_headers).json()
    assert (
        shown["last_result"]["status"] == "started" and shown["last_result"]["mission_id"] == run.mission_id
    )
    clock.now = local(0, 7, 5)  # later the same day: the occurrence is done
    assert asyncio.run(scheduler.tick()) == [] and missions(sf) == 1


def test_waits_for_a_charged_idle_mower_inside_the_window_and_says_why(client, admin_headers, sf, field_id):
    plan_id = stored_plan(sf, field_id, est_duration_s=2 * 3600)
    sid = schedule(client, admin_headers, field_id, plan_id, local(-1, 12, 0))
    clock = Clock(local(0, 7, 0))
    fleet = Fleet(sf, {"m1": 32.0})  # m2 offline
    scheduler = Scheduler(sf, fleet, clock)
    asyncio.run(scheduler.tick())
    [run] = runs(sf, sid)
    assert run.status == "waiting"
    assert run.reason == "no approved idle mower with ≥ 50 % battery: m1 has 32 % battery; m2 is offline"
    assert missions(sf) == 0

    clock.now = local(0, 18, 30)  # charged now, but two hours of mowing would not end by 20:00
    fleet.battery["m1"] = 80.0
    asyncio.run(scheduler.tick())
    [run] = runs(sf, sid)
    assert run.status == "waiting"
    assert run.reason == "the plan takes about 2.0 h: started now it would not end by 20:00"

    clock.now = local(0, 20, 0)
    asyncio.run(scheduler.tick())
    [run] = runs(sf, sid)
    assert run.status == "missed" and run.reason.startswith("not started by its deadline: the plan takes")
    assert missions(sf) == 0 and fleet.dispatched == []
    last = client.get("/api/v1/schedules", headers=admin_headers).json()[0]["last_result"]
    assert last["status"] == "missed"


def test_a_waiting_run_starts_when_a_mower_comes_free(client, admin_headers, sf, field_id):
    plan_id = stored_plan(sf, field_id)
    sid = schedule(client, admin_headers, field_id, plan_id, local(-1, 12, 0))
    clock = Clock(local(0, 7, 0))
    fleet = Fleet(sf, {"m1": 90.0})
    with sf() as db:  # m1 is busy with another mission
        db.add(MissionRecord(plan_id=plan_id, mower_id="m1", state="running", created_by="admin"))
        db.commit()
    scheduler = Scheduler(sf, fleet, clock)
    asyncio.run(scheduler.tick())
    [run] = runs(sf, sid)
    assert run.status == "waiting" and "m1 is on mission" in run.reason
    with sf() as db:
        db.execute(MissionRecord.__table__.update().values(state="completed"))
        db.commit()
    clock.now = local(0, 9, 0)
    asyncio.run(scheduler.tick())
    [run] = runs(sf, sid)
    assert run.status == "started" and run.mower_id == "m1" and len(fleet.dispatched) == 1


def test_a_restarted_backend_does_not_run_an_occurrence_again(client, admin_headers, sf, settings, field_id):
    plan_id = stored_plan(sf, field_id)
    sid = schedule(client, admin_headers, field_id, plan_id, local(-1, 12, 0))
    first = Fleet(sf, {"m1": 90.0, "m2": 90.0})
    asyncio.run(Scheduler(sf, first, Clock(local(0, 7, 0, 5))).tick())
    assert len(first.dispatched) == 1
    # a new process: its own engine, its own fleet state, the same database
    engine = make_engine(settings.database_url)
    try:
        again = Fleet(make_session_factory(engine), {"m1": 90.0, "m2": 90.0})
        restarted = Scheduler(make_session_factory(engine), again, Clock(local(0, 7, 1)))
        assert asyncio.run(restarted.tick()) == []
    finally:
        engine.dispose()
    assert again.dispatched == [] and missions(sf) == 1 and len(runs(sf, sid)) == 1


def test_two_backends_checking_at_once_start_it_once(client, admin_headers, sf, settings, field_id):
    plan_id = stored_plan(sf, field_id)
    sid = schedule(client, admin_headers, field_id, plan_id, local(-1, 12, 0))
    engine = make_engine(settings.database_url)
    try:
        other_sf = make_session_factory(engine)
        a = Fleet(sf, {"m1": 90.0, "m2": 90.0})
        b = Fleet(other_sf, {"m1": 90.0, "m2": 90.0})
        clock = Clock(local(0, 7, 0, 5))

        async def both():
            return await asyncio.gather(Scheduler(sf, a, clock).tick(), Scheduler(other_sf, b, clock).tick())

        tried = asyncio.run(both())
    finally:
        engine.dispose()
    assert sorted(len(t) for t in tried) == [0, 1]
    assert len(a.dispatched) + len(b.dispatched) == 1 and missions(sf) == 1
    [run] = runs(sf, sid)
    assert run.status == "started"


def test_a_schedule_for_a_profile_plans_at_its_run(client, admin_headers, sf, field_id):
    profile = VehicleProfile(name="small deck", cut_width_m=1.0).api()
    r = client.post("/api/v1/vehicle-profiles", json=profile, headers=admin_headers)
    assert r.status_code == 201, r.text
    with sf() as db:
        db.add(MowerRecord(id="m1", name="m1", approved=True))
        db.commit()
    body = {
        "name": "for the small deck",
        "field_id": field_id,
        "vehicle_profile_id": r.json()["id"],
        "days": ["mon"],
        "start_time": "07:00",
        "timezone": "Europe/Zurich",
    }
    r = client.post("/api/v1/schedules", json=body, headers=admin_headers)
    assert r.status_code == 201, r.text
    backdate(client, r.json()["id"], local(-1, 12, 0))
    fleet = Fleet(sf, {"m1": 60.0})
    asyncio.run(Scheduler(sf, fleet, Clock(local(0, 7, 0))).tick())
    [run] = runs(sf, r.json()["id"])
    assert run.status == "started", run.reason
    with sf() as db:
        plan = db.get(PlanRecord, db.get(MissionRecord, run.mission_id).plan_id)
        assert plan.field_id == field_id and plan.params["vehicle"]["name"] == "small deck"
        assert len(plan.geojson_local["features"]) > 0


def test_a_run_interrupted_while_starting_is_not_retried_and_fails_at_its_deadline(
    client, admin_headers, sf, field_id
):
    plan_id = stored_plan(sf, field_id)
    sid = schedule(client, admin_headers, field_id, plan_id, local(-1, 12, 0))
    with sf() as db:  # a backend claimed the occurrence, then stopped before it started anything
        db.add(
            ScheduleRun(
                schedule_id=sid, occurrence=local(0, 7, 0), deadline=local(0, 20, 0), status="starting"
            )
        )
        db.commit()
    fleet = Fleet(sf, {"m1": 90.0})
    clock = Clock(local(0, 7, 1))
    assert asyncio.run(Scheduler(sf, fleet, clock).tick()) == []
    clock.now = local(0, 20, 0)
    asyncio.run(Scheduler(sf, fleet, clock).tick())
    [run] = runs(sf, sid)
    assert run.status == "failed" and "interrupted while it was being started" in run.reason
    assert fleet.dispatched == [] and missions(sf) == 0


def test_a_disabled_schedule_does_not_run_and_a_deleted_field_takes_its_schedules(
    client, admin_headers, sf, field_id
):
    plan_id = stored_plan(sf, field_id)
    sid = schedule(client, admin_headers, field_id, plan_id, local(-1, 12, 0), enabled=False)
    backdate(client, sid, local(-1, 12, 0))
    fleet = Fleet(sf, {"m1": 90.0})
    assert asyncio.run(Scheduler(sf, fleet, Clock(local(0, 7, 0))).tick()) == []
    assert runs(sf, sid) == [] and fleet.dispatched == []
    assert client.delete(f"/api/v1/fields/{field_id}", headers=admin_headers).status_code == 204
    assert client.get("/api/v1/schedules", headers=admin_headers).json() == []
