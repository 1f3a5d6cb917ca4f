import math

import numpy as np
from plan_fixtures import paper_experiment_plan, s_shift

from onboard_agent.control.follower import PathFollower
from onboard_agent.control.registry import make_controller
from onboard_agent.plan import load_plan
from onboard_agent.sim.metrics import settling_distance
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
