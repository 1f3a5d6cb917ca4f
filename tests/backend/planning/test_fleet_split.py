"""One field split among several mowers: every part of it is some mower's, the regions overlap only at
the seams, the mowers finish at about the same time, and a wider, faster mower gets more."""

from __future__ import annotations

import pytest
import shapely
from shapely.geometry import Polygon

from backend.planning import PlanningError, plan_field
from backend.planning.fleet_split import Member, body_reach, split_field
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile

DEFAULT = plan_params(VehicleProfile())
WIDE = plan_params(VehicleProfile(name="wide", cut_width_m=2.4, max_speed_mps=2.0))


@pytest.fixture(scope="module")
def field() -> Polygon:
    """A 90 x 50 m lawn with a tree bed in it."""
    bed = Polygon([(40, 20), (48, 18), (50, 28), (42, 30)])
    return Polygon([(0, 0), (90, 0), (90, 50), (0, 50)], [bed.exterior.coords])


@pytest.fixture(scope="module")
def two_alike(field):
    return split_field(field, [Member(DEFAULT), Member(DEFAULT)])


def test_the_regions_cover_the_field_and_overlap_only_at_the_seam(field, two_alike):
    a, b = (r.region for r in two_alike.regions)
    assert shapely.union_all([a, b]).symmetric_difference(field).area < 1e-6 * field.area
    # the cores tile the field without overlapping
    ca, cb = (r.core for r in two_alike.regions)
    assert ca.intersection(cb).area < 1e-6
    assert abs(ca.area + cb.area - field.area) < 1e-6 * field.area
    # the overlap is a band along the cut: margin plus each body's reach past its deck, no wider
    band = two_alike.margin_m + 2 * body_reach(DEFAULT)
    overlap = a.intersection(b)
    assert overlap.area > 0
    assert two_alike.cut_bearing_deg == pytest.approx(90.0)  # along the long axis, east-west
    assert overlap.area <= band * 90 * 1.01
    assert overlap.bounds[3] - overlap.bounds[1] <= band * 1.01
    # no region holds the tree bed
    bed = Polygon(field.interiors[0])
    assert a.intersection(bed).area < 1e-6 and b.intersection(bed).area < 1e-6


def test_two_alike_mowers_finish_at_about_the_same_time_and_in_about_half_the_time(field, two_alike):
    times = [r.est_duration_s for r in two_alike.regions]
    assert max(times) <= 1.15 * min(times)
    # one mower alone, planned as the regions are (no edge passes: see fleet_split._plan_regions)
    alone = plan_field(field, DEFAULT, shared=field)
    assert alone.stats["edge_passes"] == 0
    assert max(times) < 0.65 * alone.stats["est_duration_s"]
    # on a field this small keeping them 5 m apart costs a start delay, never more than a third of the time
    assert two_alike.makespan_s < 0.8 * alone.stats["est_duration_s"]
    # what the two leave uncut together is about what one leaves alone
    assert two_alike.predicted_missed_fraction <= alone.stats["predicted_missed_fraction"] + 0.01


def test_each_region_is_planned_for_its_own_mower(field):
    split = split_field(field, [Member(WIDE), Member(DEFAULT)])
    wide, narrow = split.for_member(0), split.for_member(1)
    assert wide.plan.stats["cut_width_m"] == pytest.approx(2.4)
    assert narrow.plan.stats["cut_width_m"] == pytest.approx(1.2)
    # the wider, faster deck takes the larger share, and the times stay close
    assert wide.core.area > 1.5 * narrow.core.area
    assert max(wide.est_duration_s, narrow.est_duration_s) <= 1.3 * min(
        wide.est_duration_s, narrow.est_duration_s
    )


def test_a_mower_gets_the_region_nearest_to_where_it_stands(field):
    east, west = Member(DEFAULT, position=(95.0, 25.0)), Member(DEFAULT, position=(-5.0, 25.0))
    split = split_field(field, [east, west], cut_bearing_deg=0.0, rounds=0)  # cuts north-south
    assert split.for_member(0).core.centroid.x > 45 > split.for_member(1).core.centroid.x
    assert split.for_member(0).region.distance(shapely.Point(95, 25)) < 10


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"members": []}, "1 to 16 mowers"),
        ({"margin_m": -1.0}, "overlap margin"),
        ({"rounds": 9}, "rounds"),
        ({"cut_bearing_deg": float("nan")}, "cut bearing"),
    ],
)
def test_bad_input_is_refused_with_a_reason(field, kwargs, message):
    args = {"members": [Member(DEFAULT)], **kwargs}
    with pytest.raises(PlanningError, match=message):
        split_field(field, **args)


def test_a_field_too_narrow_to_share_says_which_region(field):
    strip = Polygon([(0, 0), (200, 0), (200, 6), (0, 6)])
    with pytest.raises(PlanningError, match="region"):
        split_field(strip, [Member(DEFAULT)] * 4, cut_bearing_deg=90.0, rounds=0)


def test_the_split_keeps_its_mowers_the_safety_distance_apart(two_alike):
    assert two_alike.schedule is not None
    assert two_alike.closest_approach_m is not None
    assert two_alike.closest_approach_m >= two_alike.schedule.safety_distance_m == 5.0
    # the makespan counts the start delays
    ends = [d + r.est_duration_s for d, r in zip(two_alike.schedule.delays_s, two_alike.regions, strict=True)]
    assert two_alike.makespan_s == pytest.approx(max(ends))
