"""High availability with real processes: two `mowfleet serve` replicas on PostgreSQL behind nginx, a
zenoh-python router, simulated agents on missions. A replica is SIGKILLed mid-mission; the other takes
its mowers over. No mower halts (the heartbeat it watches is the service's), every sample the agents
published is stored once, the missions complete, and a live client through the proxy keeps receiving the
whole fleet's telemetry."""

from __future__ import annotations

import time

import httpx
import pytest

from tests.conftest import _pg_database
from tests.system.harness import agent_record, stored_track, wait_for
from tests.system.replicas import Cluster, ReconnectingLive
from tests.system.test_faults import PLAN, SMALL, assert_every_published_sample_stored
from tests.system.test_fleet_missions import field_and_plan

MOWERS = ("m1", "m2")


@pytest.fixture
def pg_url():
    gen = _pg_database()
    yield next(gen)
    gen.close()


@pytest.fixture
def cluster(tmp_path, pg_url):
    c = Cluster(tmp_path, pg_url, replicas=2)
    try:
        yield c
    finally:
        c.stop()


# two backends, two mowers and their missions on a shared machine: many minutes when it is loaded
@pytest.mark.timeout(1200)
def test_failover_replica_killed_mid_mission_no_mower_halts_nothing_lost(cluster, pg_url):
    c = cluster
    for mid in MOWERS:
        c.register(mid)
        c.start_agent(mid)
    # the fleet is shared: each replica owns one of the two mowers
    wait_for(lambda: {c.owner(m) for m in MOWERS} == set(c.replicas), 60, "one mower leased per replica")
    live = ReconnectingLive(f"ws://127.0.0.1:{c.port}/api/v1/live?token={c.token}")
    try:
        missions = {}
        for mid in MOWERS:
            plan = field_and_plan(c, *SMALL, params=PLAN, mower_id=mid)
            m = c.ok("POST", "/missions", json={"plan_id": plan["id"], "mower_id": mid})
            # asked of the replica that does not own the mower: it has the owner dispatch it
            other = next(r for r in c.replicas if r != c.owner(mid))
            r = httpx.post(
                f"{c.replicas[other].base}/api/v1/missions/{m['id']}/dispatch", headers=c.headers, timeout=120
            )
            assert r.status_code == 200, r.text
            missions[mid] = m["id"]
        for mission_id in missions.values():
            c.wait_state(mission_id, "running", 60)
        # mission changes reach a live client whichever replica wrote them (one of the two is the other's)
        for mission_id in missions.values():
            wait_for(
                lambda mission_id=mission_id: any(
                    x.get("type") == "mission" and x["mission_id"] == mission_id for x in list(live.messages)
                ),
                60,
                f"mission {mission_id} on the live feed",
            )
        wait_for(lambda: c.mission(missions["m1"])["progress"] > 0.15, 120, "progress")

        victim = c.owner("m1")
        assert victim is not None
        survivor = next(r for r in c.replicas if r != victim)
        killed_at = time.time()
        c.kill_replica(victim)
        wait_for(lambda: c.owner("m1") == survivor, 30, f"{survivor} owns m1")
        taken_s = time.time() - killed_at  # printed, not asserted: the machine's speed, not the design's

        for mission_id in missions.values():
            c.wait_state(mission_id, "completed", 600)

        # no mower halted: no sample of either mission has a safety stop, no link-loss alert was raised
        for mid, mission_id in missions.items():
            record = [t for t in agent_record(c.endpoint, mid) if t.mission_id == mission_id]
            assert record, f"{mid} published nothing for its mission"
            stops = [(t.seq, t.safety) for t in record if t.safety]
            assert not stops, f"{mid} halted: {stops[:5]}"
        alerts = c.query("SELECT mower_id, code FROM alerts WHERE code = 'link_lost'")
        assert not alerts, alerts

        # nothing lost, nothing doubled: every sample published for each mission is stored once
        for mid, mission_id in missions.items():
            n = assert_every_published_sample_stored(
                c, mission_id, lambda mission_id=mission_id: stored_track(pg_url, mission_id), mower_id=mid
            )
            print(f"failover: {mid} {n} samples stored once each")

        # the survivor (the only replica behind the proxy now) owns both and asked m1 for what it lacked
        stats = c.ok("GET", "/fleet/stats")
        assert stats["replica"]["id"] == survivor and stats["replica"]["owned"] == len(MOWERS)
        assert stats["replayed"] > 0
        print(f"failover: m1 owned by {survivor} {taken_s:.2f} s after the kill")

        # the live client (through the proxy) saw both mowers after the kill, with at most one reconnect
        for mid in MOWERS:
            after = [t for t in live.telemetry_of(mid) if t["t"] > killed_at]
            assert after, f"no live telemetry of {mid} after the kill"
        assert live.connects <= 2
    finally:
        live.close()
