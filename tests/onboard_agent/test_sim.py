import math

import numpy as np
import pytest

from onboard_agent.control.follower import PathFollower
from onboard_agent.control.registry import make_controller
from onboard_agent.plan import load_plan
from onboard_agent.sim.faults import SimFault
from onboard_agent.sim.metrics import settling_distance
from onboard_agent.sim.reference_plans import paper_experiment_plan, s_shift
from onboard_agent.sim.runner import SimConfig, simulate
from onboard_agent.sim.vehicle import VehicleSim


def small_plan():
    doc = paper_experiment_plan(length=8.0, n_lines=3)
    return load_plan(doc, local=True)


def test_simulation_is_deterministic_by_seed():
    a = simulate(small_plan(), make_controller("lqr"), SimConfig(seed=7))
    b = simulate(small_plan(), make_controller("lqr"), SimConfig(seed=7))
    c = simulate(small_plan(), make_controller("lqr"), SimConfig(seed=8))
    assert np.array_equal(a.xy, b.xy) and np.array_equal(a.e, b.e)
    assert not np.array_equal(a.xy, c.xy)


def test_follower_drives_cusps_and_reports_progress():
    plan = small_plan()
    run = simulate(plan, make_controller("pure_pursuit"), SimConfig(seed=1))
    assert run.completed and run.cusps == len(plan.legs()) - 1 == 2
    # both directions were driven and every plan segment was visited in order
    assert set(np.unique(run.direction)) == {-1, 1}
    visited = [int(s) for i, s in enumerate(run.segment) if i == 0 or s != run.segment[i - 1]]
    assert visited == sorted(visited) and visited[-1] == len(plan.segments) - 1


def test_follower_status_for_an_executor():
    from onboard_agent.control.base import VehicleState

    plan = small_plan()
    follower = PathFollower(plan, make_controller("lqr"), speed=1.5)
    state = VehicleState(0.1, 1.0, math.pi / 2)
    cmd = follower.update(state, 0.05)
    st = follower.status
    assert st.state == "tracking" and st.kind == "swath" and st.direction == 1
    assert st.cross_track_m < 0  # right of travel
    assert 0.0 < st.fraction < 0.2
    assert cmd.speed == 0.0 and cmd.steer > 0.0  # pre-steering: wheels turn left before moving off
    assert abs(cmd.steer) <= math.radians(30) + 1e-9
    for _ in range(10):  # the wheels follow the command; once there, the follower moves off
        state.steer = cmd.steer
        cmd = follower.update(state, 0.05)
    assert cmd.speed > 0.0


def test_follower_sets_the_steering_standing_at_a_cusp_before_it_leaves():
    from onboard_agent.control.base import VehicleState
    from onboard_agent.plan import Plan, PlanSegment

    radius = 3.0
    straight = np.array([[0.0, 0.0], [0.0, 5.0]])
    th = np.linspace(0.0, math.pi / 2, 40)  # reverse from (0, 5) towards -y, curving left of travel (+x)
    arc = np.column_stack([radius * (1 - np.cos(th)), 5.0 - radius * np.sin(th)])
    plan = Plan([PlanSegment(0, "swath", 1, True, straight), PlanSegment(1, "turn", -1, True, arc)])
    follower = PathFollower(plan, make_controller("lqr"), speed=1.5)
    state = VehicleState(0.0, 5.0, math.pi / 2)  # stopped at the end of the forward leg, wheels straight
    cmd = follower.update(state, 0.05)
    assert follower.leg == 1 and follower.cusps == 1
    want = -math.atan(1.6 / radius)  # reversing along a left curve of travel: wheels to the right
    assert cmd.speed == 0.0 and cmd.steer == pytest.approx(want, abs=math.radians(3.0))
    rate = math.radians(40.0) * 0.05
    for _ in range(200):  # the wheels turn at their rate limit; the mower stands until they are there
        if cmd.speed != 0.0:
            break
        state.steer += max(-rate, min(rate, cmd.steer - state.steer))
        cmd = follower.update(state, 0.05)
    assert cmd.speed < 0.0  # it moves off, in reverse, with the wheels already turned
    assert abs(state.steer - cmd.steer) <= math.radians(1.0) and state.steer < math.radians(-20.0)


def test_vehicle_steering_lag_and_rate_limit():
    veh = VehicleSim()
    for _ in range(10):  # 0.1 s
        veh.step(math.radians(30), 0.0, 0.01)
    assert math.degrees(veh.steer) <= 4.0 + 1e-6  # 40 deg/s rate limit
    for _ in range(300):
        veh.step(math.radians(90), 0.0, 0.01)
    assert math.degrees(veh.steer) == 30.0 or abs(math.degrees(veh.steer) - 30.0) < 1e-6


def test_s_shift_respects_the_minimum_turning_radius():
    pts = s_shift((0.0, 0.0), 1, 1.2, 2.8, 0.25)
    assert np.allclose(pts[-1], [1.2, 2 * 2.8 * math.sin(math.acos(1 - 1.2 / 5.6))])
    d = np.diff(pts, axis=0)
    assert np.max(np.hypot(*d.T)) <= 0.25 + 1e-9
    h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    curvature = np.abs(np.diff(h)) / np.hypot(*d.T)[1:]
    assert np.max(curvature) <= 1 / 2.77


def test_settling_distance():
    dist = np.linspace(0, 10, 11)
    e = np.array([1.0, 0.5, 0.2, 0.06, 0.04, 0.03, 0.06, 0.02, 0.01, 0.0, 0.0])
    assert settling_distance(dist, e) == 7.0


def test_a_steering_bias_that_drives_the_cutter_off_the_plan_halts_the_run():
    plan = load_plan(paper_experiment_plan(length=20.0, n_lines=3), local=True)
    clean = simulate(plan, make_controller("lqr"), SimConfig(seed=1))
    assert clean.completed and clean.halted_reason is None
    bias = SimFault("steering_bias", 20.0, at_s=5.0)
    run = simulate(plan, make_controller("lqr"), SimConfig(seed=1, faults=(bias,)))
    assert not run.completed and run.halted_reason == "off_path"
    assert "off the plan" in run.halted_message
    # it stopped on the first swath, as soon as the cutter was 0.3 m off (the real error was too)
    assert run.duration_s < clean.duration_s / 2
    crossed = run.t[np.abs(run.e) > 0.3]
    assert len(crossed) and run.duration_s - crossed[0] < 5.0


def test_tilt_compensation_takes_the_antennas_lean_on_a_slope_out_of_the_fixes():
    from dataclasses import replace

    from onboard_agent.sim.gnss import GnssConfig
    from onboard_agent.sim.reference_plans import straight_plan
    from onboard_agent.sim.report import summarize

    plan = load_plan(straight_plan(30.0), local=True)  # northwards, across a slope falling to the east
    slope = (SimFault("lever_arm", 0.3), SimFault("slope", 10.0))
    east = replace(GnssConfig(), downhill_deg=0.0)

    def rms(**options) -> float:
        cfg = SimConfig(seed=2, faults=slope, **options)
        run = simulate(plan, make_controller("lqr"), cfg)
        return summarize(run, plan, cut_width=1.2)["cross_track_rms_m"]

    leaning = rms(gnss=east)  # 0.3 m up, 10 deg: the antenna leans 5.2 cm downhill, off the line
    assert leaning > 0.04
    assert rms(gnss=replace(east, attitude=True), antenna_height=0.3) < 0.015  # roll from the receiver
    assert rms(gnss=east, antenna_height=0.3) > 0.04  # a height without an attitude changes nothing


def test_the_vehicle_can_disagree_with_the_controllers_model():
    def drive(**mismatch) -> VehicleSim:
        v = VehicleSim(**mismatch)
        for _ in range(400):  # 10 s at 1 m/s, steering straight ahead
            v.step(0.0, 1.0, 0.025)
        return v

    exact = drive()
    assert exact.y == 0.0 and exact.x == pytest.approx(9.5, abs=0.1)
    assert drive(slip_long=0.05).x == pytest.approx(0.95 * exact.x, rel=1e-6)
    assert drive(slip_lat=0.02).y == pytest.approx(-0.02 * exact.x, rel=0.02)  # slides to its right
    assert drive(steer_bias=math.radians(1)).yaw > 0.05  # a left bias turns it left
    # 1 deg of backlash: a command reversed by 0.8 deg does not reach the wheels at all
    v = VehicleSim(backlash=math.radians(1.0))
    for cmd in (math.radians(5), math.radians(4.2)):
        for _ in range(200):
            v.step(cmd, 0.0, 0.025)
    assert math.degrees(v.steer) == pytest.approx(4.5, abs=0.01)
