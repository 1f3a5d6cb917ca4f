"""High availability with real processes: two `mowfleet serve` replicas on PostgreSQL behind nginx, a
zenoh-python router, simulated agents on missions. A replica is SIGKILLed mid-mission; the other takes
its mowers over. No mower halts (the heartbeat it watches is the service's), every sample the agents
published is stored once, the missions complete, and a live client through the proxy keeps receiving the
whole fleet's telemetry. Before the kill, a client of the replica that does not own a mower sees that
mower's covered fraction, relayed by its owner."""

from __future__ import annotations

import itertools
import time

import httpx
import pytest

from tests.conftest import _pg_database
from tests.system.harness import agent_record, stored_track, wait_for
from tests.system.replicas import Cluster, ReconnectingLive
from tests.system.test_faults import PLAN, assert_every_published_sample_stored
from tests.system.test_fleet_missions import field_and_plan

MOWERS = ("m1", "m2")
# 12 x 8 m: seven swaths there and back (two 12 x 8 m lawns are the smallest the mower's body turns on in
# tests/system/test_multipart_field.py), about 25 s of the wall clock at the cluster's five times real time,
# of which a replica or a router dies at 15 % and the rest is driven through the survivor
FIELD = (12, 8)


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
    # before the kill: a client of each replica itself (not through the proxy), for m1's covered fraction
    first_owner = c.owner("m1")
    assert first_owner is not None
    on_owner, on_other = (
        ReconnectingLive(f"ws://127.0.0.1:{c.replica_ports[r]}/api/v1/live?token={c.token}")
        for r in (first_owner, next(r for r in c.replicas if r != first_owner))
    )
    try:
        missions = {}
        for mid in MOWERS:
            plan = field_and_plan(c, *FIELD, params=PLAN, mower_id=mid)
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
        relayed_coverage(on_owner, on_other, c.mission(missions["m1"])["covered_fraction"])
        on_owner.close()
        on_other.close()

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
        on_owner.close()
        on_other.close()


def _covered_m1(live: ReconnectingLive) -> list[float]:
    """m1's covered fraction in each live telemetry message the client got."""
    return [
        m["covered_fraction"]
        for m in list(live.messages)
        if m.get("type") == "telemetry" and m.get("mower_id") == "m1" and "covered_fraction" in m
    ]


def relayed_coverage(on_owner: ReconnectingLive, on_other: ReconnectingLive, stored: float) -> None:
    """Only the owner of a mower keeps its mission's coverage; a client of the other replica sees it too,
    relayed: between 0 and 1, never going back, and never ahead of what the owner showed by then."""
    wait_for(lambda: [f for f in _covered_m1(on_other) if f > 0.05], 180, "m1's covered fraction relayed")
    seen = _covered_m1(on_other)
    assert all(0.0 <= f <= 1.0 for f in seen)
    assert seen == sorted(seen), "the relayed covered fraction went back"
    # it is the owner's figure, a moment late: never ahead of what the owner showed by then
    assert max(seen) <= max(_covered_m1(on_owner)) + 1e-9
    print(f"relayed coverage: m1 {max(seen):.3f} on the other replica, {stored:.3f} by the API")


def _start_missions(c: Cluster) -> dict[str, int]:
    """A mission for each mower, dispatched through the proxy; returns mower id -> mission id, running."""
    missions = {}
    for mid in MOWERS:
        plan = field_and_plan(c, *FIELD, params=PLAN, mower_id=mid)
        m = c.ok("POST", "/missions", json={"plan_id": plan["id"], "mower_id": mid})
        c.ok("POST", f"/missions/{m['id']}/dispatch")
        missions[mid] = m["id"]
    for mission_id in missions.values():
        c.wait_state(mission_id, "running", 60)
    return missions


def _largest_gap(arrivals: list[float], start: float, end: float) -> float:
    """The longest time between two live messages of a mower within [start, end]."""
    inside = [start, *[a for a in arrivals if start <= a <= end], end]
    return max(b - a for a, b in itertools.pairwise(inside))


@pytest.fixture
def mesh(tmp_path, pg_url):
    """Two replicas, each first a client of another router of a two-router mesh; the mowers know both
    routers, the first first."""
    c = Cluster(tmp_path, pg_url, replicas=2, routers=2)
    try:
        yield c
    finally:
        c.stop()


@pytest.mark.timeout(1200)
def test_failover_router_killed_mid_mission_no_mower_halts_nothing_lost(mesh, pg_url):
    c = mesh
    for mid in MOWERS:
        c.register(mid)
        c.start_agent(mid)  # --zenoh with both routers
    wait_for(lambda: {c.owner(m) for m in MOWERS} == set(c.replicas), 60, "one mower leased per replica")
    live = ReconnectingLive(f"ws://127.0.0.1:{c.port}/api/v1/live?token={c.token}")
    try:
        missions = _start_missions(c)
        wait_for(lambda: c.mission(missions["m1"])["progress"] > 0.15, 120, "progress")
        owners = {m: c.owner(m) for m in MOWERS}

        # the first router dies like its host: the mowers and the replica that were its clients go on
        # through the second, which the other replica was on all along
        seq_at_kill = {m: live.telemetry_of(m)[-1]["seq"] for m in MOWERS}
        killed_at = time.time()
        c.routers[0].kill()
        back = {}
        for mid in MOWERS:
            after = wait_for(
                lambda mid=mid: [a for a in live.arrivals_of(mid) if a > killed_at], 60, f"{mid} live again"
            )
            back[mid] = after[0] - killed_at
        for mission_id in missions.values():
            c.wait_state(mission_id, "completed", 600)
        gaps = {mid: _largest_gap(live.arrivals_of(mid), killed_at - 5, killed_at + 30) for mid in MOWERS}

        # no mower halted: no sample of either mission has a safety stop, no link-loss alert was raised
        for mid, mission_id in missions.items():
            record = [t for t in agent_record(c.endpoint, mid) if t.mission_id == mission_id]
            assert record, f"{mid} published nothing for its mission"
            stops = [(t.seq, t.safety) for t in record if t.safety]
            assert not stops, f"{mid} halted: {stops[:5]}"
        alerts = c.query("SELECT mower_id, code FROM alerts WHERE code = 'link_lost'")
        assert not alerts, alerts

        for name, b in c.replicas.items():
            stats = httpx.get(f"{b.base}/api/v1/fleet/stats", headers=c.headers, timeout=30).json()
            print(f"router failover: {name} owns {stats['replica']['owned']}, replayed {stats['replayed']}")
        print(f"router failover: seq at the kill {seq_at_kill}, owners {owners}")
        # nothing lost, nothing doubled: every sample published for each mission is stored once
        for mid, mission_id in missions.items():
            n = assert_every_published_sample_stored(
                c, mission_id, lambda mission_id=mission_id: stored_track(pg_url, mission_id), mower_id=mid
            )
            print(f"router failover: {mid} {n} samples stored once each")
        # no replica died, so no mower changed hands, and the live client stayed connected (or reconnected
        # once)
        assert {m: c.owner(m) for m in MOWERS} == owners
        assert live.connects <= 2
        for mid in MOWERS:
            print(
                f"router failover: {mid} live again {back[mid]:.2f} s after the kill, "
                f"longest live gap {gaps[mid]:.2f} s"
            )
    finally:
        live.close()
