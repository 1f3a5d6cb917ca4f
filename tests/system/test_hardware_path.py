"""A whole mission on the real agent's hardware path, every part its own process on 127.0.0.1.

- ``mowfleet serve``: the backend, over the REST API;
- ``mower-agent rig``: the CiA 402 drives and the ARS408 radars, emulated on two channels of a CAN hub that
  speaks the socketcand protocol, and the vehicle simulator moved by what the emulated drives really do,
  its receiver's NMEA served over TCP;
- ``mower-agent run`` without ``--sim``: ``CanDrives`` and the ``RadarDriver`` on python-can's ``socketcand``
  interface, the NMEA read from TCP: what it would run on the mower, with other channel strings.

The agent runs on the wall clock (its drives' handshake is in real milliseconds): the field is small.
"""

from __future__ import annotations

import math

import pytest

from tests.system.harness import wait_for
from tests.system.test_fleet_missions import FRAME, field_and_plan

# The drives tolerate a controller silent for 15 s, and are missed after 6 s (on the mower 0.2 s and 0.3 s):
# on a loaded test machine the agent, the rig and the CAN hub between them are processes that may all wait
# for the CPU for seconds (a 2 s tolerance tripped once at a load of 27 on two cores, and a tripped drive
# waits for an operator: the mission would never end). The handshake itself is the drive tests' business.
GENEROUS_DRIVES = ("--handshake-timeout-ms", "15000", "--drive-heartbeat-ms", "2000")
# The receiver's NMEA and the radars' frames cross the rig's TCP sockets: on a loaded machine one comes
# 0.5 s late (the mower's limits for a serial receiver and a CAN radar), and each such halt stops and
# restarts the mower, once at the field's edge, where the geofence then held it for an operator. Here a
# sensor is stale after 3 s; the staleness halts themselves are the safety tests' business
# (tests/onboard_agent/test_safety.py, test_agent.py).
GENEROUS_SENSORS = ("--fix-stale-ms", "3000", "--radar-timeout-ms", "3000")
# The link's policy is the fault tests' business: here a backend that a loaded machine leaves unheard for
# the 3 s link timeout must not halt the mower until an operator resumes (the mission would never end).
MOW_ON = ("--link-loss", "continue")
PLAN = {"pattern": "round_trip", "headland_passes": 0, "angle_deg": 90}  # swaths along the 10 m side


def telemetry(system, mower_id: str) -> dict:
    return system.ok("GET", f"/mowers/{mower_id}")["telemetry"]


def bring_to_start(system, rig, mower_id: str, plan: dict) -> tuple[float, float]:
    """The operator drives the mower to the plan's start: its cutter on the first point, facing along it."""
    first = plan["geojson"]["features"][0]
    (x0, y0), (x1, y1) = (FRAME.to_local(*p) for p in first["geometry"]["coordinates"][:2])
    yaw = math.atan2(y1 - y0, x1 - x0) + (math.pi if first["properties"]["direction"] == "reverse" else 0.0)
    offset = system.ok("GET", f"/mowers/{mower_id}")["vehicle"]["cutter_offset_m"]
    lon, lat = FRAME.to_wgs84(x0 - offset * math.cos(yaw), y0 - offset * math.sin(yaw))
    rig.command(place={"lon": lon, "lat": lat, "yaw_rad": yaw})
    return x0, y0


@pytest.mark.timeout(900)  # the mission runs on the wall clock: a minute, more on a loaded machine
def test_a_mission_on_the_hardware_path_stops_for_an_obstacle_and_runs_to_completion(sqlite_system):
    system = sqlite_system  # the hardware path is the mower's business: one database is enough
    rig = system.start_rig((FRAME.lon0, FRAME.lat0))  # the mower waits at the simulated home
    system.register("hw1")
    system.start_agent("hw1", *rig.agent_args(), *GENEROUS_DRIVES, *GENEROUS_SENSORS, *MOW_ON, sim=False)
    plan = field_and_plan(system, 10, 5, params=PLAN, mower_id="hw1")  # about 36 m of driving
    x0, y0 = bring_to_start(system, rig, "hw1", plan)
    # the agent reads where it now stands from the receiver's NMEA
    wait_for(
        lambda: math.dist(FRAME.to_local((t := telemetry(system, "hw1"))["lon"], t["lat"]), (x0, y0)) < 1.5,
        60,
        "the mower's position at the plan's start",
    )
    assert telemetry(system, "hw1")["radar"] == "ars408"

    m = system.ok("POST", "/missions", json={"plan_id": plan["id"], "mower_id": "hw1"})
    system.ok("POST", f"/missions/{m['id']}/dispatch")
    system.wait_state(m["id"], "running", 60)
    wait_for(lambda: rig.command(pose=None)["speed_mps"] > 0.5, 60, "the emulated drives moving the mower")

    # someone steps in front of the mower: the front radar sees them 1.5 m ahead
    rig.command(radar={"sensor": 0, "objects": [[1.5, 0.2]]})
    wait_for(lambda: abs(rig.command(pose=None)["speed_mps"]) < 0.01, 60, "the mower stopped")

    def alerts() -> set[str]:
        return {a["code"] for a in system.ok("GET", "/alerts") if a["mission_id"] == m["id"]}

    wait_for(lambda: "obstacle" in alerts(), 60, "the obstacle alert in the backend")
    wait_for(lambda: "obstacle" in (telemetry(system, "hw1")["safety"] or ""), 60, "the reason in telemetry")
    assert system.mission(m["id"])["state"] == "running"  # halted in place, not given up

    rig.command(radar={"sensor": 0, "objects": []})  # the way is clear again
    try:
        done = system.wait_state(m["id"], "completed", 600)
    except AssertionError as exc:  # say what holds the mower: a halt that waits for an operator, or slowness
        t = telemetry(system, "hw1")
        raise AssertionError(
            f"{exc}; the mower reports {t.get('mission_state')}, progress {t.get('progress')}, speed "
            f"{t.get('speed_mps')} m/s, safety {t.get('safety')!r}; alerts {sorted(alerts())}"
        ) from None
    states = [t["to_state"] for t in done["transitions"]]
    assert states == ["pending", "dispatched", "running", "completed"], states
    assert done["progress"] == 1.0
    assert "drive_fault" not in alerts(), alerts()
    # the telemetry is stored: the mission's track covers the field
    track = system.ok("GET", f"/missions/{m['id']}/track")
    assert sum(len(f["geometry"]["coordinates"]) for f in track["features"]) > 20
    predicted = 1.0 - plan["stats"]["predicted_missed_fraction"]
    # at least as planned (measured from the stored track, it came out 6 points above the prediction on this
    # small field in one run: more mown than planned is no fault)
    assert predicted - 0.02 <= done["covered_fraction"] <= 1.0, (done["covered_fraction"], predicted)
