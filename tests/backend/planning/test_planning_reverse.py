"""The reverse limit holds for the whole run of backing, not for each manoeuvre of it alone."""

import numpy as np
import pytest
from shapely.geometry import Polygon, box

from backend.planning import PlanParams, Segment, plan_field
from backend.planning.metrics import check_constraints
from backend.planning.reverse import MAX_REVERSE_RUN_M, limit_reverse_runs, routers_for
from backend.planning.sample_fields import lawn_obstacle
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile

W, R = 1.2, 2.77


def backed_runs(segments) -> list[float]:
    """Metres of every stretch of consecutive segments driven in reverse with the cutter off, counted
    here without the planner's own helpers."""
    runs, run = [], 0.0
    for seg in segments:
        if seg.direction == "reverse" and not seg.cutting:
            run += float(np.hypot(*np.diff(seg.coords, axis=0).T).sum())
        else:
            runs.append(run)
            run = 0.0
    return [*runs, run]


def u_field() -> Polygon:
    return Polygon([(0, 0), (120, 0), (120, 90), (85, 90), (85, 30), (35, 30), (35, 90), (0, 90)])


@pytest.mark.parametrize(
    ("make", "params"),
    [
        # the U's route backed 80.8 m along a whole swath out of an arm; the lawn's cleanup backed out of
        # a corner and on into the next, 33.3 m in one go
        (u_field, PlanParams(W, R)),
        (lawn_obstacle, PlanParams(W, R)),
        # the default body: the ways onto the passes along the edges back in as well
        (lambda: box(0, 0, 40, 25), plan_params(VehicleProfile())),
    ],
    ids=["U field", "lawn with obstacle", "lawn, default body"],
)
def test_no_run_of_backing_is_longer_than_the_limit(make, params):
    field = make()
    plan = plan_field(field, params)
    runs = backed_runs(plan.segments)
    assert max(runs) <= MAX_REVERSE_RUN_M + 1e-6
    assert plan.stats["longest_reverse_run_m"] == pytest.approx(max(runs), abs=1e-6)
    assert check_constraints(plan.segments, field, params.cut_width_m, params.turn_radius, plan.exempt)["ok"]
    assert plan.stats.get("violations", 0) == 0


def test_a_long_run_at_the_end_of_a_route_is_planned_again_to_the_same_pose():
    """Two reverse manoeuvres at the end of a route, 15 m each: together 30 m of backing."""
    field = box(0, 0, 60, 40)
    swath = Segment(np.column_stack([np.full(121, 30.0), np.linspace(5, 35, 121)]), "swath")
    first = Segment(
        np.column_stack([np.full(61, 30.0), np.linspace(35, 20, 61)]), "transit", "reverse", False
    )
    second = Segment(
        np.column_stack([np.full(61, 30.0), np.linspace(20, 5, 61)]), "transit", "reverse", False
    )
    out, mapping = limit_reverse_runs(
        [swath, first, second],
        lambda: routers_for(field, W, PlanParams(W, R).turn_radius, [], MAX_REVERSE_RUN_M),
    )
    assert max(backed_runs(out)) <= MAX_REVERSE_RUN_M + 1e-6
    assert out[0] is swath and mapping[0] == [0] and mapping[1] == mapping[2] != []
    assert np.allclose(out[-1].coords[-1], (30.0, 5.0), atol=1e-6)  # the route still ends where it did
    assert check_constraints(out, field, W, PlanParams(W, R).turn_radius)["ok"]
