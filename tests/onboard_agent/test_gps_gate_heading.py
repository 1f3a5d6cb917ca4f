import math

import numpy as np
import pytest

from onboard_agent.control.registry import make_controller
from onboard_agent.gps.gate import FixGate
from onboard_agent.gps.heading import HeadingSelector, true_heading_from_yaw, yaw_from_course
from onboard_agent.plan import load_plan
from onboard_agent.sim.gnss import GnssConfig, GnssEvent
from onboard_agent.sim.reference_plans import straight_plan
from onboard_agent.sim.runner import SimConfig, simulate


def test_gate_needs_consecutive_rtk_fixed_fixes():
    gate = FixGate(confirm=3, max_age_s=0.5)
    assert not gate.update(0.0, 4)
    assert not gate.update(0.2, 4)
    assert gate.update(0.4, 4)
    assert not gate.update(0.6, 5)  # one float fix withdraws autonomy at once
    assert not gate.update(0.8, 4)
    assert not gate.update(1.0, 4)
    assert gate.update(1.2, 4)
    assert not gate.ok(1.8)  # silence
    assert "silent" in gate.reason(1.8)


def test_dual_antenna_heading_is_the_body_heading_whatever_the_direction():
    sel = HeadingSelector()
    yaw = math.radians(30.0)
    sel.on_true_heading(0.0, true_heading_from_yaw(yaw))
    for direction in (1, -1):
        got, source = sel.yaw(0.1, direction)
        assert source == "hdt" and got == pytest.approx(yaw)


def test_course_over_ground_is_turned_round_when_reversing():
    yaw = math.radians(30.0)
    cog_reversing = true_heading_from_yaw(yaw + math.pi)  # travelling backward
    assert yaw_from_course(cog_reversing, -1) == pytest.approx(yaw)
    sel = HeadingSelector()
    sel.on_course(0.0, cog_reversing, 1.0)
    got, source = sel.yaw(0.1, -1)
    assert source == "cog" and got == pytest.approx(yaw)
    sel.on_course(0.2, cog_reversing, 0.1)  # too slow: no heading
    assert sel.yaw(0.3, -1) is None


def test_reversing_on_course_over_ground_alone_still_tracks():
    plan = load_plan(straight_plan(30.0, "reverse"), local=True)
    cfg = SimConfig(seed=3, start_pose=(0.2, 30.0, math.pi / 2), max_time_s=60.0)
    cfg.gnss = GnssConfig(dual_antenna=False)
    run = simulate(plan, make_controller("lqr"), cfg)
    assert run.completed
    assert np.max(np.abs(run.e[run.dist > run.dist[-1] - 8.0])) < 0.06


def test_outage_stops_the_mower_and_it_resumes_after_rtk_fixed_returns():
    plan = load_plan(straight_plan(30.0), local=True)
    cfg = SimConfig(seed=2, max_time_s=80.0)
    cfg.gnss = GnssConfig(events=(GnssEvent(6.0, 12.0, "outage"), GnssEvent(14.0, 15.0, "float")))
    run = simulate(plan, make_controller("lqr"), cfg)
    assert run.completed
    during = (run.t > 9.0) & (run.t < 12.0)
    assert not run.autonomous[during].any()
    moved = np.hypot(*(run.rear_xy[during][-1] - run.rear_xy[during][0]))
    assert moved < 0.05  # stopped within 3 s of losing the fix, and held
    assert not run.autonomous[(run.t > 14.3) & (run.t < 15.0)].any()
