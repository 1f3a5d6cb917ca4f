"""The plan's est_duration_s against the onboard stack driving the plan in simulation."""

import json

import numpy as np
import pytest
from shapely.geometry import Polygon

from backend.planning import PlanParams, plan_field
from backend.planning.timing import drive_seconds
from backend.planning.types import Segment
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


def test_estimate_holds_over_the_paper_fields_line_changes(tmp_path, capsys, paper_field):
    """The first 20 swaths of the paper field and their line changes: S-shifts with clothoids, a cusp
    with the wheels set standing before each, straights backed up before the reverse ones."""
    plan = plan_field(paper_field, PlanParams(W, R))
    doc = plan.to_feature_collection()
    swaths = [i for i, f in enumerate(doc["features"]) if f["properties"]["kind"] == "swath"]
    doc["features"] = doc["features"][: swaths[20]]
    path = tmp_path / "plan.geojson"
    path.write_text(json.dumps(doc))
    first = [
        Segment(np.array(f["geometry"]["coordinates"]), f["properties"]["kind"], f["properties"]["direction"])
        for f in doc["features"]
    ]
    est = drive_seconds(first, 1.5, 1.5)
    assert agent_main(["simulate", str(path), "--local", "--seed", "1", "--speed", "1.5"]) == 0
    sim = json.loads(capsys.readouterr().out)
    assert sim["completed"] and sim["cusps"] >= 19
    assert est == pytest.approx(sim["duration_s"], rel=0.05)
