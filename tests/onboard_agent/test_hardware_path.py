"""A whole mission on the real agent's hardware path: CANopen drives, NMEA over TCP and ARS408 radars, each
emulated at its own interface (:class:`~onboard_agent.sim.rig.HardwareRig`), the loop on the wall clock."""

from __future__ import annotations

import math
import threading
import time

from test_agent import ORIGIN, make_order

from onboard_agent.agent import AgentConfig, MowerAgent
from onboard_agent.gps.source import open_source
from onboard_agent.motors import CanDrives
from onboard_agent.motors.config import MotorConfig
from onboard_agent.radar.driver import RadarDriver
from onboard_agent.runtime import run_loop
from onboard_agent.safety import Reason
from onboard_agent.sim.rig import HardwareRig
from protocol.geo import LocalFrame
from protocol.messages import EventKind, MissionState
from tests.support.priority import wall_clock_priority


def wait_for(predicate, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_a_mission_runs_to_the_end_on_the_hardware_path_and_an_obstacle_ahead_stops_it():
    frame = LocalFrame(*ORIGIN)
    order = make_order(lines=2, length=12.0)
    # the rig's threads and the agent's loop at a raised priority (tests/support/priority.py)
    with wall_clock_priority(), HardwareRig(frame, can="hw-path", radar_can="hw-path-radar", seed=4) as rig:
        # the operator has driven the mower to the plan's start: its cutter on the first point
        (x0, y0), (x1, y1) = order.plan["features"][0]["geometry"]["coordinates"][:2]
        yaw = math.atan2(y1 - y0, x1 - x0)
        rig.place(frame, x0 - 0.8 * math.cos(yaw), y0 - 0.8 * math.sin(yaw), yaw)
        # the drives tolerate a controller silent for 15 s and are missed after 6 s (on the mower 0.2 s and
        # 0.3 s), as in the system test (tests/system/test_hardware_path.py): the loop, the rig's drives and
        # its receiver run on the wall clock as threads of one process, which a loaded machine may stall for
        # seconds (0.3 s tripped at a load of 28 on two cores, and a drive fault waits for an operator); the
        # handshake's and the heartbeat's own timings are the drives' tests' (tests/onboard_agent/motors)
        motors = CanDrives(rig.can, MotorConfig(handshake_timeout_ms=15000, drive_heartbeat_ms=2000))
        motors.start()
        radar = RadarDriver(rig.radar_can)
        radar.start()
        events, telemetry = [], []
        agent = MowerAgent(
            # the receiver and the radars are stale after 3 s, not the mower's 0.5 s: their bytes and frames
            # come from threads that a loaded machine may make late, and each staleness halt stops and
            # restarts the mower (those halts are test_safety's and test_agent's business)
            AgentConfig(mower_id="hw1", home=ORIGIN, fix_stale_s=3.0, radar_timeout_s=3.0),
            motors=motors,
            nmea_source=open_source(rig.gps),
            radar=radar,
            publish_event=events.append,
            publish_telemetry=telemetry.append,
        )
        stop = threading.Event()
        loop = threading.Thread(target=run_loop, args=(agent, stop), daemon=True)
        loop.start()
        try:
            assert wait_for(lambda: agent._decision is not None and not agent._decision.findings, 60.0), (
                agent._decision and agent._decision.message
            )
            assert agent.on_mission(order).accepted
            assert wait_for(lambda: abs(rig.world.vehicle.v) > 1.0, 60.0), (
                agent._decision.message,
                agent.mission and agent.mission.state,
                agent.motors.status(),
                rig.world.vehicle,
            )
            rig.radar.set_objects(0, [(1.5, 0.2)])  # someone steps in front of the mower
            # the loop and the emulated interfaces run on the wall clock: a loaded machine makes them late,
            # so the waits are generous (a stop that never comes still fails)
            assert wait_for(lambda: Reason.OBSTACLE in agent._decision.reasons, 30.0)
            assert wait_for(lambda: abs(rig.world.vehicle.v) < 0.01, 30.0)
            assert any(e.kind == EventKind.alert and e.code == "obstacle" for e in events)
            rig.radar.set_objects(0, [])
            assert wait_for(lambda: agent.mission is None, 120.0), agent._decision.message
            assert agent.finished.state == MissionState.completed
            assert telemetry[-1].radar == "ars408"
        finally:
            stop.set()
            loop.join(timeout=2.0)
            agent.vehicle.close()
            radar.close()
            motors.close()
