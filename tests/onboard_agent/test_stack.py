"""The tracking stack as a mission executor uses it: NMEA bytes in, commands and progress out."""

import math

from onboard_agent.control.registry import make_controller
from onboard_agent.control.stack import TrackingStack
from onboard_agent.gps.heading import true_heading_from_yaw
from onboard_agent.plan import load_plan
from onboard_agent.sim import nmea_emit
from onboard_agent.sim.reference_plans import straight_plan, to_wgs84


def epoch(plan, x, y, yaw, quality=4):
    lon, lat = plan.frame.to_wgs84(x, y)
    return nmea_emit.gga(36000.0, lat, lon, quality) + nmea_emit.hdt(true_heading_from_yaw(yaw))


def test_stack_waits_for_rtk_fixed_then_drives_and_pauses_on_float():
    plan = load_plan(to_wgs84(straight_plan(20.0), 8.54, 47.37))
    stack = TrackingStack(plan, make_controller("lqr"), frame=plan.frame)
    t = 0.0
    speeds = []
    for k in range(40):  # 2 s at 20 Hz, fixes at 5 Hz
        if k % 4 == 0:
            stack.feed_nmea(epoch(plan, 0.1, 0.5, math.pi / 2), t)
        speeds.append(stack.step(t, 0.05).speed)
        t += 0.05
    assert speeds[0] == 0.0  # no fix yet
    assert not any(speeds[:16])  # fewer than 5 consecutive RTK fixed fixes
    assert speeds[-1] > 0.0
    st = stack.status
    assert st.kind == "swath" and st.cutting and st.direction == 1
    assert st.cross_track_m < 0.0 and 0.0 < st.fraction < 0.2
    assert stack.command.steer > 0.0  # right of the path: steer left

    stack.feed_nmea(epoch(plan, 0.1, 0.6, math.pi / 2, quality=5), t)
    assert not stack.autonomous(t)
    assert "RTK fixed" in stack.gate.reason(t)
    v0 = stack.step(t, 0.05).speed
    for _ in range(20):
        t += 0.05
        v = stack.step(t, 0.05).speed
    assert 0.0 <= v < v0  # braking on RTK float
    assert "silent" in stack.gate.reason(t)
