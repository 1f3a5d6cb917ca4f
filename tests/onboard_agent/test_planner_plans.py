"""The tracking stack on the coverage planner's own plans: cusps followed by cutting S-shifts.

The planner's round trip ends every swath in a cusp and starts the next one with an S-shift (after 0.6 m
backed up straight when it is driven in reverse), then mows headland passes. What users see: the swaths and
headland passes are cut where planned, forward and in reverse, the line changes within 10 cm RMS, and
tracking leaves hardly more of the field unmowed than the plan itself.
"""

import math

import numpy as np
import pytest
from shapely.geometry import Polygon, mapping

from backend.planning import PlanParams, plan_field
from onboard_agent.control.registry import make_controller
from onboard_agent.plan import Plan, PlanSegment, load_plan, rear_axle_plan
from onboard_agent.sim.report import summarize
from onboard_agent.sim.runner import SimConfig, simulate

FIELDS = {
    "rectangle": Polygon([(-15, -9), (15, -9), (15, 9), (-15, 9)]),
    "quadrilateral": Polygon([(0, 0), (20, -3), (24, 12), (3, 14)]),
    "pentagon": Polygon([(0, 0), (22, -4), (26, 10), (12, 18), (-2, 12)]),
}
# rms and p95 bounds per field: the targets (2 cm, 4 cm); on the pentagon the reverse swaths are only 8 to
# 19 m long, so the first metres after each reverse S-shift (where the trailing cutter is still settling onto
# the line) are a larger share of them
BOUNDS = {"rectangle": (0.02, 0.04), "quadrilateral": (0.02, 0.04), "pentagon": (0.025, 0.06)}
CUT_WIDTH = 1.2


def planner_plan(field: Polygon) -> tuple[Plan, dict]:
    planned = plan_field(
        field, PlanParams(cut_width_m=CUT_WIDTH, min_turn_radius_m=2.77, pattern="round_trip")
    )
    doc = planned.to_feature_collection()
    doc["field"] = mapping(field)
    return load_plan(doc, local=True), doc["stats"]


@pytest.fixture(scope="module", params=sorted(FIELDS))
def driven(request):
    plan, stats = planner_plan(FIELDS[request.param])
    run = simulate(plan, make_controller("lqr"), SimConfig(seed=3))
    return request.param, plan, stats, run, summarize(run, plan, cut_width=CUT_WIDTH)


def test_the_plan_has_cusps_followed_directly_by_cutting_s_shifts(driven):
    _, plan, stats, run, _ = driven
    kinds = [(s.kind, s.direction, s.cutting) for s in plan.segments]
    assert ("turn", -1, True) in kinds and ("turn", 1, True) in kinds and stats["reversals"] >= 6
    assert run.completed and run.cusps == len(plan.legs()) - 1


def test_swaths_and_headland_passes_are_cut_where_planned_in_both_directions(driven):
    name, *_, s = driven
    rms, p95 = BOUNDS[name]
    for direction in ("forward", "reverse"):
        assert s[f"cross_track_rms_{direction}_m"] <= rms
        assert s[f"cross_track_p95_{direction}_m"] <= p95
    assert s["cross_track_max_reverse_m"] <= 0.10
    # the cleanup stage's short passes into corners are driven in from a turn and backed out before the
    # tracker settles (5-60 cm here): they stay within the off-path limit that the supervisor allows them
    assert s["cross_track_cleanup_max_m"] is None or s["cross_track_cleanup_max_m"] <= 1.0
    # forward, a headland pass can start with up to ~25 cm left from the transit before it: the planner's arcs
    # of radius R are a little tighter than the cutter, 0.8 m ahead of the rear axle, can follow: sqrt(R²+d²)
    assert s["cross_track_max_forward_m"] <= 0.30


def test_tracking_adds_little_to_the_unmowed_share_of_the_plan(driven):
    _, _, stats, _, s = driven
    assert s["missed_fraction"] <= stats["predicted_missed_fraction"] + 0.01
    # the line changes: S-shifts continuous in curvature, the reverse ones after a straight backed up
    # from the cusp (started right at the cusp on arcs they were cut 20 cm RMS, 44 cm at most, off)
    assert s["cross_track_turn_rms_m"] <= 0.10
    assert s["cross_track_turn_max_m"] <= 0.20


def test_rear_axle_path_is_the_tractrix_of_the_cutter_path():
    radius, d = 4.0, 0.8
    th = np.linspace(0.0, math.pi, 400)
    arc = np.column_stack([radius * np.sin(th), radius * (1 - np.cos(th))])
    straight = np.column_stack([np.linspace(-6.0, 0.0, 25), np.zeros(25)])
    plan = Plan([PlanSegment(0, "swath", 1, True, straight), PlanSegment(1, "turn", 1, True, arc)])
    rear = rear_axle_plan(plan, d)
    assert np.allclose(rear.segments[0].points[[0, -1]], [[-6.8, 0.0], [-0.8, 0.0]], atol=1e-6)
    # well into the arc the rear axle runs on the inner circle of radius sqrt(R^2 - d^2), d behind the cutter
    tail = rear.segments[1].points[-20:]
    r = np.hypot(tail[:, 0], tail[:, 1] - radius)
    assert np.allclose(r, math.sqrt(radius**2 - d**2), atol=0.01)
    assert rear.segments[1].length == pytest.approx(plan.segments[1].length)  # progress counts plan metres


def test_the_vehicle_pre_steers_at_a_cusp_before_moving_off():
    plan, _ = planner_plan(FIELDS["quadrilateral"])
    run = simulate(plan, make_controller("lqr"), SimConfig(seed=1, max_time_s=60.0))
    first_cusp = int(np.argmax(run.direction < 0))
    moved = np.hypot(*(run.rear_xy[first_cusp : first_cusp + 5] - run.rear_xy[first_cusp]).T)
    assert np.max(moved) < 0.01  # half a second standing while the wheels turn
