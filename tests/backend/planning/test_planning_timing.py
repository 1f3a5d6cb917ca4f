"""The plan's est_duration_s against the onboard stack driving the plan in simulation."""

import json

import pytest
from shapely.geometry import Polygon

from backend.planning import PlanParams, plan_field
from onboard_agent.cli import main as agent_main

W, R = 1.2, 2.77


@pytest.mark.parametrize(
    "field",
    [
        Polygon([(0, 0), (24, 0), (24, 14), (0, 14)]),
        Polygon([(0, 0), (22, 0), (26, 13), (-2, 12)]),  # oblique ends: S-shifts off square line ends
    ],
)
def test_estimated_duration_is_within_5_percent_of_the_simulated_mission(tmp_path, capsys, field):
    plan = plan_field(field, PlanParams(W, R))
    path = tmp_path / "plan.geojson"
    path.write_text(json.dumps(plan.to_feature_collection()))
    assert agent_main(["simulate", str(path), "--local", "--seed", "1", "--speed", "1.5"]) == 0
    sim = json.loads(capsys.readouterr().out)
    assert sim["completed"]
    assert plan.stats["est_duration_s"] == pytest.approx(sim["duration_s"], rel=0.05)
