"""The cleanup stage: what the plan leaves uncut is mowed when the mower can get there, and named when not."""

import pytest
from shapely.geometry import Point, Polygon

from backend.planning import PlanParams, plan_field
from backend.planning.cleanup import unmowed
from backend.planning.metrics import check_constraints
from backend.planning.sample_fields import fairway_three_bunkers, lawn, lawn_obstacle

W, R = 1.2, 2.77


def _plan(field):
    plan = plan_field(field, PlanParams(W, R))
    c = check_constraints(plan.segments, field, W, R, plan.exempt)
    assert c["ok"], c
    return plan


def _every_piece_listed(plan, field, over_m2=1.0):
    """Every piece of grass over ``over_m2`` left by the path is named in the stats, with a reason."""
    named = plan.stats["unmowed_regions"]
    for r in named:
        assert r["area_m2"] > 0 and r["reason"] and len(r["at"]) == 2
    for piece in unmowed(plan.segments, field, W):
        if piece.area > over_m2:
            assert any(piece.distance(Point(r["at"])) < 0.5 for r in named), piece.wkt


@pytest.mark.parametrize(("make", "limit"), [(lawn, 0.005), (lawn_obstacle, 0.008)])
def test_small_lawns_have_their_corners_and_swath_ends_mowed(make, limit):
    # the rounded corners (2.6 m2 each) and the wedges at the swath ends used to leave 2.0 % (3.4 % with
    # the obstacle) uncut
    field = make()
    plan = _plan(field)
    assert plan.stats["predicted_missed_fraction"] <= limit
    assert plan.stats["cleanup_passes"] + plan.stats["corner_detour_passes"] > 0
    _every_piece_listed(plan, field)


def test_the_paper_fields_corners_are_mowed_on_the_way_round(paper_field):
    # the corners the turning circle rounds off used to be mowed after the last headland pass, from
    # wherever it ended: 290 m of driving to three corners, 3 % of the whole path
    plan = _plan(paper_field)
    assert plan.stats["corner_detour_passes"] >= 2
    assert all(p.area < 1.0 for p in unmowed(plan.segments, paper_field, W))
    start = plan.stats["cleanup_from_seq"]
    after = sum(s.length for s in plan.segments[start:]) if start is not None else 0.0
    # what is still driven after the path is a pass or two to a strip, not a tour of the corners
    assert after < 0.02 * plan.stats["path_length_m"]
    assert plan.stats["path_length_m"] * W / paper_field.area < 1.10
    assert plan.stats["predicted_missed_fraction"] <= 0.003
    # the mower drives the detours as it drives cleanup passes (with its off-path limits for turns)
    features = plan.to_feature_collection()["features"]
    for seq in plan.stats["corner_detour_seqs"]:
        assert features[seq]["properties"]["cleanup"] is True
    assert not any(f["properties"].get("cleanup") for f in features if f["properties"]["kind"] == "headland")


def test_the_grass_between_two_bunkers_3_m_apart_is_mowed():
    field = fairway_three_bunkers()
    b1, b2 = (Polygon(h) for h in list(field.interiors)[:2])
    assert 2.9 < b1.distance(b2) < 3.3
    gap = b1.union(b2).convex_hull.difference(b1).difference(b2)
    plan = _plan(field)
    pieces = [p.intersection(gap).area for p in unmowed(plan.segments, field, W)]
    assert max(pieces, default=0.0) < 1.0  # no piece over 1 m2 (smaller ones only where worth the drive)
    assert sum(pieces) < 0.03 * gap.area
    assert plan.stats["predicted_missed_fraction"] <= 0.01
    _every_piece_listed(plan, field)


def test_unmowed_regions_are_given_in_the_plans_frame():
    field = lawn()
    plan = plan_field(field, PlanParams(W, R))
    shifted = plan.to_feature_collection(lambda cs: [(x + 1000.0, y - 5.0) for x, y in cs])["stats"]
    for here, there in zip(plan.stats["unmowed_regions"], shifted["unmowed_regions"], strict=True):
        assert there["at"] == pytest.approx([here["at"][0] + 1000.0, here["at"][1] - 5.0])
        assert there["reason"] == here["reason"]
