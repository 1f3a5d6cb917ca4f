"""Faults survived with the backend and simulated agents as real processes over Zenoh TCP on 127.0.0.1.

Each test drives a real mission part of the way, breaks something (SIGKILL, a cut link, a lost database, a
lost RTK fix, an obstacle) and checks that the mower fails safe, nothing is lost and the system comes back.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Callable

import pytest

from tests.system.harness import System, wait_for
from tests.system.proxy import CuttableProxy
from tests.system.test_fleet_missions import field_and_plan

EVERY_SAMPLE = {"MOWFLEET_TRACK_RESOLUTION_M": "0", "MOWFLEET_TRACK_MAX_INTERVAL_S": "0"}
PLAN = {"pattern": "round_trip", "headland_passes": 0, "angle_deg": "auto"}
# A fault that strikes at a fraction of the mission comes sooner on a smaller field; a test that leaves the
# mower driving for a while of wall-clock time (outages, alerts) keeps the large one, so that its mission
# cannot end before the test looks, however fast the machine.
SMALL = (24, 14)


def start_mission(system: System, mower_id: str = "m1", size=(40, 24)) -> dict:
    plan = field_and_plan(system, *size, params=PLAN, mower_id=mower_id)
    m = system.ok("POST", "/missions", json={"plan_id": plan["id"], "mower_id": mower_id})
    system.ok("POST", f"/missions/{m['id']}/dispatch")
    system.wait_state(m["id"], "running", 60)
    return m


def telemetry(system: System, mower_id: str = "m1") -> dict:
    return system.ok("GET", f"/mowers/{mower_id}")["telemetry"]


def track_seqs(db_path, mission_id: int) -> list[tuple[str, int]]:
    with sqlite3.connect(db_path) as conn:
        return conn.execute(
            "SELECT boot, seq FROM track_points WHERE mission_id = ? ORDER BY boot, seq", (mission_id,)
        ).fetchall()


def gaps(rows: list[tuple[str, int]]) -> int:
    seqs = {s for _, s in rows}
    return len(set(range(min(seqs), max(seqs) + 1)) - seqs) if seqs else -1


def assert_every_published_sample_stored(
    system: System, mission_id: int, stored: Callable[[], list[tuple[str, int]]], mower_id: str = "m1"
) -> int:
    """Loss counted against what was published: every sample the agent published for the mission, from
    its first to its last, is read back from the database, once, and nothing it did not publish is."""
    sent = system.published(mower_id, mission_id)
    assert sent, "the mower published nothing for the mission"
    top = {b: max(s for bb, s in sent if bb == b) for b, _ in sent}

    def so_far() -> list[tuple[str, int]]:  # what was published up to the record asked for above
        return [(b, s) for b, s in stored() if s <= top.get(b, -1)]

    try:
        rows = wait_for(lambda: set(r := so_far()) >= sent and r, 60, "every published sample stored")
    except AssertionError:
        missing = sorted(sent - set(so_far()))
        raise AssertionError(
            f"{len(missing)} of {len(sent)} published samples lost, first {missing[:5]}"
        ) from None
    assert len(rows) == len(set(rows)), "a sample was stored twice"
    assert set(rows) == sent, f"stored but never published: {sorted(set(rows) - sent)[:5]}"
    return len(sent)


@pytest.fixture
def system(sqlite_system):
    """Faults once, on SQLite (the database outage test below uses PostgreSQL)."""
    return sqlite_system


@pytest.fixture
def every_sample_system(tmp_path):
    s = System(tmp_path)
    s.start_backend(EVERY_SAMPLE)
    yield s
    s.stop()


def test_agent_killed_mid_mission_resumes_where_it_stopped(system):
    system.register("m1")
    system.start_agent("m1")
    m = start_mission(system, size=SMALL)
    wait_for(lambda: system.mission(m["id"])["progress"] > 0.15, 120, "progress")
    system.kill_agent("m1")
    before = system.mission(m["id"])
    seg = telemetry(system)["segment"]
    time.sleep(1.0)
    system.start_agent("m1")
    system.wait_online("m1")
    t = wait_for(
        lambda: (x := telemetry(system))["mission_id"] == m["id"] and x, 60, "telemetry of the mission"
    )
    assert t["segment"] >= seg - 1  # it took up the mission where it had got to
    try:
        after = wait_for(
            lambda: (x := system.mission(m["id"]))["progress"] > before["progress"] + 0.05 and x,
            120,
            "progress after the restart",
        )
    except AssertionError as exc:  # say what the mower reports, to tell a halt from slowness
        raise AssertionError(f"{exc}; the mower's latest telemetry: {telemetry(system)}") from None
    assert after["state"] == "running"
    assert after["covered_fraction"] > before["covered_fraction"]  # coverage goes on


def test_backend_killed_mid_mission_loses_no_sample_and_reconciles(every_sample_system):
    system = every_sample_system
    system.register("m1")
    system.start_agent("m1")
    m = start_mission(system, size=SMALL)
    wait_for(lambda: system.mission(m["id"])["progress"] > 0.1, 120, "progress")
    system.kill_backend()
    time.sleep(6.0)  # longer than the link timeout: the mower halts (its configured policy)
    system.start_backend()
    t0 = time.monotonic()
    wait_for(lambda: system.ok("GET", "/mowers/m1")["online"], 60, "mower back online")
    state = wait_for(lambda: (x := system.mission(m["id"]))["state"] == "running" and x, 60, "reconciled")
    reconciled_s = time.monotonic() - t0  # printed below; how fast is the machine's, not asserted
    halted = telemetry(system)
    assert halted["speed_mps"] == 0.0 and "link" in (halted["safety"] or "")
    # telemetry published while the backend was down was kept by the agent and filled in
    db = system.root / "backend" / "mowfleet.db"
    # the operator resumes; the mission goes on
    system.ok("POST", f"/missions/{m['id']}/resume")
    wait_for(lambda: abs(telemetry(system)["speed_mps"]) > 0.3, 60, "moving again")
    assert state["progress"] > 0.1
    n = assert_every_published_sample_stored(system, m["id"], lambda: track_seqs(db, m["id"]))
    print(f"backend kill: reconciled in {reconciled_s:.1f} s, {n} samples, none lost")


def test_link_cut_halts_after_the_timeout_and_resumes_only_on_command(every_sample_system):
    system = every_sample_system
    proxy = CuttableProxy(system.zport)
    try:
        system.register("m1")
        system.start_agent("m1", zenoh=f"tcp/127.0.0.1:{proxy.port}")
        m = start_mission(system, size=SMALL)
        wait_for(lambda: system.mission(m["id"])["progress"] > 0.05, 120, "progress")
        cut_at = time.time()
        proxy.cut()
        time.sleep(15.0)  # the 3 s timeout, the halt however late a loaded machine makes it, then halted
        proxy.restore()
        restored_at = time.time()
        wait_for(lambda: system.ok("GET", "/mowers/m1")["online"], 60, "link back")
        db = system.root / "backend" / "mowfleet.db"

        def filled() -> bool:
            with sqlite3.connect(db) as conn:
                newest = conn.execute(
                    "SELECT max(t) FROM track_points WHERE mission_id = ?", (m["id"],)
                ).fetchone()
            return newest[0] is not None and newest[0] > restored_at and gaps(track_seqs(db, m["id"])) == 0

        wait_for(filled, 60, "the cut filled in")
        assert_every_published_sample_stored(system, m["id"], lambda: track_seqs(db, m["id"]))
        with sqlite3.connect(db) as conn:
            rows = conn.execute(
                "SELECT t, speed_mps FROM track_points WHERE mission_id = ? AND t > ? ORDER BY seq",
                (m["id"], cut_at),
            ).fetchall()
        during = [(t, v) for t, v in rows if t <= restored_at]
        # the halt is the stop that lasts to the end of the cut (a stop at a cusp is brief)
        last_moving = max(i for i, (_, v) in enumerate(during) if v != 0.0)
        stopped_at = during[last_moving + 1][0]
        halt_after = stopped_at - cut_at
        # the 3 s link timeout runs from the last heartbeat (every 0.5 s) before the cut: never before it;
        # after it, as soon as the agent's loop gets the CPU: however late a loaded machine makes that, while
        # the link is still cut, not because it came back
        assert 3.0 - 0.5 <= halt_after < restored_at - cut_at, halt_after
        time.sleep(2.0)
        assert telemetry(system)["speed_mps"] == 0.0  # link back, still halted: only a command resumes
        system.ok("POST", f"/missions/{m['id']}/resume")
        wait_for(lambda: abs(telemetry(system)["speed_mps"]) > 0.3, 60, "moving again")
        print(f"link cut: halted {halt_after:.2f} s after the cut")
    finally:
        proxy.close()


def test_lost_rtk_fix_and_obstacle_stop_the_mower_and_alert_the_operator(system):
    system.register("m1")
    system.start_agent("m1")
    live = system.live()
    try:
        m = start_mission(system)
        wait_for(lambda: abs(telemetry(system)["speed_mps"]) > 1.0, 60, "mowing")
        system.sim("m1", gnss="float")
        wait_for(lambda: telemetry(system)["speed_mps"] == 0.0, 60, "stop on RTK float")
        wait_for(lambda: any(a["code"] == "fix_lost" for a in live.of_type("alert")), 60, "fix alert")
        system.sim("m1", gnss="fixed")
        wait_for(lambda: abs(telemetry(system)["speed_mps"]) > 0.3, 60, "going on when the fix is back")
        system.sim("m1", obstacle_m=1.0)
        wait_for(lambda: telemetry(system)["speed_mps"] == 0.0, 60, "stop for the obstacle")
        wait_for(lambda: any(a["code"] == "obstacle" for a in live.of_type("alert")), 60, "obstacle alert")
        alerts = system.ok("GET", "/alerts?unacknowledged=true")
        assert {"fix_lost", "obstacle"} <= {a["code"] for a in alerts}
        system.sim("m1", obstacle_m=None)
        wait_for(lambda: abs(telemetry(system)["speed_mps"]) > 0.3, 60, "going on when the way is clear")
        assert system.mission(m["id"])["state"] == "running"
        acked = system.ok("POST", f"/alerts/{alerts[0]['id']}/acknowledge")
        assert acked["acknowledged_by"] == "admin"
    finally:
        live.close()


def test_database_unavailable_answers_503_buffers_ingest_and_loses_nothing(tmp_path, proxied_pg):
    proxy = proxied_pg.proxy
    system = System(tmp_path, database_url=proxied_pg.url + "?connect_timeout=3")
    try:
        system.start_backend(EVERY_SAMPLE)
        system.register("m1")
        system.start_agent("m1")
        m = start_mission(system)
        wait_for(lambda: system.mission(m["id"])["progress"] > 0.05, 120, "progress")
        proxy.cut()
        r = wait_for(lambda: (x := system.api("GET", "/fields")).status_code == 503 and x, 60, "503")
        assert "database unavailable" in r.json()["detail"]
        time.sleep(8.0)  # the mower goes on; the backend buffers its telemetry
        proxy.restore()
        wait_for(lambda: system.api("GET", "/fields").status_code == 200, 60, "database back")
        n = assert_every_published_sample_stored(system, m["id"], lambda: proxied_pg.stored_track(m["id"]))
        assert n > 100
        print(f"database outage: {n} samples stored, none lost")
    finally:
        system.stop()
