import json

import pytest

from onboard_agent.control.path import LegPath
from onboard_agent.plan import FORWARD, REVERSE, PlanError, load_plan
from onboard_agent.sim.reference_plans import paper_experiment_plan, straight_plan, to_wgs84


def test_round_trip_plan_splits_into_legs_at_direction_changes():
    plan = load_plan(paper_experiment_plan(), local=True)
    legs = plan.legs()
    assert [leg.direction for leg in legs] == [FORWARD, REVERSE] * 4
    assert plan.field is not None and plan.field.area == pytest.approx(9.6 * 30)
    # every segment belongs to exactly one leg, in order
    assert [i for leg in legs for i in leg.segment_indices] == list(range(len(plan.segments)))


def test_wgs84_plan_is_projected_into_the_origin_frame(tmp_path):
    local = load_plan(paper_experiment_plan(), local=True)
    path = tmp_path / "plan.geojson"
    path.write_text(json.dumps(to_wgs84(paper_experiment_plan(), 8.54, 47.37)))
    wgs = load_plan(path)
    assert wgs.frame is not None
    for a, b in zip(local.segments, wgs.segments, strict=True):
        assert abs(a.points - b.points).max() < 1e-3
    assert wgs.field.area == pytest.approx(local.field.area, rel=1e-4)


def test_projection_sign_and_arc_length():
    plan = load_plan(straight_plan(20.0), local=True)
    path = LegPath(plan.legs()[0])
    p = path.project(-0.3, 5.0)  # travel +y: -x is on the left
    assert p.e == pytest.approx(0.3) and p.s == pytest.approx(5.0)
    rev = LegPath(load_plan(straight_plan(20.0, "reverse"), local=True).legs()[0])
    q = rev.project(-0.3, 5.0)  # travel -y: -x is on the right
    assert q.e == pytest.approx(-0.3) and q.s == pytest.approx(15.0)
    assert path.project(0.0, 25.0, hint=path.n_edges - 1).s == pytest.approx(25.0)  # past the end


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ({"type": "Feature"}, "FeatureCollection"),
        ({"type": "FeatureCollection", "features": []}, "no features"),
        ({"type": "FeatureCollection", "features": [{"geometry": {"type": "Point"}}]}, "LineString"),
        (
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "geometry": {"type": "LineString", "coordinates": [[0, 0], [0, 1]]},
                        "properties": {"direction": "sideways"},
                    }
                ],
            },
            "direction",
        ),
        (
            {
                "type": "FeatureCollection",
                "features": [{"geometry": {"type": "LineString", "coordinates": [[0, 0]]}, "properties": {}}],
            },
            "two",
        ),
    ],
)
def test_bad_plans_raise_plan_errors_saying_where(doc, message):
    with pytest.raises(PlanError, match=message):
        load_plan(doc, local=True)


def test_wgs84_plan_without_origin_uses_its_first_coordinate():
    doc = to_wgs84(straight_plan(10.0), 8.54, 47.37)
    doc.pop("origin")
    plan = load_plan(doc)
    assert plan.frame.lon0 == doc["features"][0]["geometry"]["coordinates"][0][0]
    assert abs(plan.segments[0].points[0]).max() < 1e-6
    assert plan.segments[0].length == pytest.approx(10.0, abs=1e-3)
