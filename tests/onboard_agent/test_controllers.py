"""Each tracker converges on a straight line from an offset, through the whole simulated stack."""

import math

import numpy as np
import pytest

from onboard_agent.control.base import PathRef, VehicleState
from onboard_agent.control.lqr import LqrDelayController
from onboard_agent.control.path import LegPath
from onboard_agent.control.pure_pursuit import PurePursuitController
from onboard_agent.control.registry import CONTROLLERS, make_controller
from onboard_agent.control.stanley import StanleyController
from onboard_agent.control.zhou import ZhouController, reverse_angle, zhou_law
from onboard_agent.plan import load_plan
from onboard_agent.sim.metrics import settling_distance
from onboard_agent.sim.reference_plans import straight_plan
from onboard_agent.sim.runner import SimConfig, simulate

LENGTH = 40.0


def run_straight(controller, direction: str, offset: float, seed: int = 1):
    plan = load_plan(straight_plan(LENGTH, direction), local=True)
    y0 = 0.0 if direction == "forward" else LENGTH
    cfg = SimConfig(seed=seed, start_pose=(offset, y0, math.pi / 2), max_time_s=70.0)
    return simulate(plan, controller, cfg)


def tail_error(run, metres: float = 10.0) -> float:
    d = run.dist
    mask = d >= d[-1] - metres
    return float(np.max(np.abs(run.e[mask])))


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_converges_forward_from_an_offset(name):
    run = run_straight(make_controller(name), "forward", offset=0.5)
    assert run.completed
    assert abs(run.e[0]) == pytest.approx(0.5, abs=0.01)
    assert tail_error(run) < 0.05


@pytest.mark.parametrize("name", [n for n in sorted(CONTROLLERS) if make_controller(n).supports_reverse])
def test_converges_in_reverse_from_an_offset(name):
    run = run_straight(make_controller(name), "reverse", offset=0.5)
    assert run.completed
    assert tail_error(run) < 0.05


def test_naive_reverse_of_the_paper_law_diverges_and_the_sign_flip_converges():
    naive = run_straight(ZhouController(naive_reverse=True), "reverse", offset=0.3)
    ours = run_straight(ZhouController(), "reverse", offset=0.3)
    assert np.max(np.abs(naive.e)) > 1.0
    assert ours.completed and tail_error(ours) < 0.05


def test_stanley_refuses_reverse_and_the_follower_hands_reverse_to_a_fallback():
    plan = load_plan(straight_plan(10.0, "reverse"), local=True)
    ref = PathRef(LegPath(plan.legs()[0]), -1, -1.0, 0)
    with pytest.raises(ValueError):
        StanleyController().steer(VehicleState(0.0, 10.0, math.pi / 2), ref, 0.05)
    run = run_straight(StanleyController(), "reverse", offset=0.2)
    assert run.completed and tail_error(run) < 0.05


def test_paper_law_cases_and_symmetry():
    tm = math.radians(30)
    assert zhou_law(0.0, 0.0, tm, 1.0, 2.0) == 0.0  # case (1)
    assert zhou_law(0.5, 0.0, tm, 1.0, 2.0) == pytest.approx(-tm / 2)  # (7): left of path, steer right
    assert zhou_law(1.5, 0.2, tm, 1.0, 2.0) == -tm  # (8)
    assert zhou_law(1.5, -0.2, tm, 1.0, 2.0) == pytest.approx(0.2 - tm)  # (8)
    assert zhou_law(3.0, 0.1, tm, 1.0, 2.0) == -tm  # (9)
    for d in (-3.0, -1.5, -0.4, 0.4, 1.5, 3.0):
        for a in (-2.0, -0.3, 0.0, 0.3, 2.0):
            assert zhou_law(-d, -a, tm, 1.0, 2.0) == pytest.approx(-zhou_law(d, a, tm, 1.0, 2.0))
    assert reverse_angle(math.pi - 0.1) == pytest.approx(-0.1)  # eq. (12)
    assert reverse_angle(-math.pi + 0.1) == pytest.approx(0.1)


def test_pure_pursuit_lookahead_is_speed_scheduled():
    pp = PurePursuitController()
    assert pp.lookahead(0.0) == pp.lookahead_min
    assert pp.lookahead(1.5) > pp.lookahead(0.5)
    assert pp.lookahead(100.0) == pp.lookahead_max


def test_lqr_gain_is_stabilising_for_the_lagged_model():
    from onboard_agent.control.lqr import discrete_model

    c = LqrDelayController()
    for u in (0.3, 1.0, 1.5, 2.5):
        a, b = discrete_model(u, c.wheelbase, c.steer_tau, c.control_dt)
        k = np.array(c.gain(u))
        assert np.max(np.abs(np.linalg.eigvals(a - b @ k[None, :]))) < 1.0


@pytest.mark.parametrize("direction", ["forward", "reverse"])
@pytest.mark.parametrize("offset", [-1.0, 1.0])
def test_lqr_settles_a_1_m_step_within_6_m_forward_and_in_reverse(direction, offset):
    # settling as the benchmark counts it: distance driven until the true cutter centre stays within 5 cm;
    # in reverse the cutter trails the rear axle and first swings further out
    run = run_straight(make_controller("lqr"), direction, offset=offset, seed=2)
    assert run.completed and abs(run.e[0]) == pytest.approx(1.0, abs=0.01)
    assert settling_distance(run.dist, run.e) <= 6.0


def test_lqr_reverse_heading_weight_follows_the_curvature_near_the_rear_axle():
    c = LqrDelayController()
    straight = load_plan(straight_plan(10.0, "reverse"), local=True)
    ref = PathRef(LegPath(straight.legs()[0]), -1, -1.5, 0)
    assert c.curve_weight(ref, 5.0) == 0.0
    assert c.gain(1.5, -1, 0.0) == c.gain(1.5, 1)  # a straight reverse line: the forward weights (L3)
    th = np.linspace(0.0, 1.0, 41)  # an arc of radius 3 m, driven in reverse
    arc = [[3.0 * math.sin(t), 3.0 * (1.0 - math.cos(t))] for t in th]
    doc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"kind": "turn", "direction": "reverse", "cutting": True},
                "geometry": {"type": "LineString", "coordinates": arc},
            }
        ],
    }
    curved = PathRef(LegPath(load_plan(doc, local=True).legs()[0]), -1, -1.5, 0)
    assert c.curve_weight(curved, 1.5) == 1.0
    k_e, k_psi, _ = c.gain(1.5, -1, 1.0)
    k_e_fwd, k_psi_fwd, _ = c.gain(1.5, 1)
    assert k_psi / k_e > 1.2 * k_psi_fwd / k_e_fwd  # heading damped more where the path curves
