"""Keeping mowers apart: the forecast distance is between body outlines over time, a region may be
driven backwards, a start delay is given when directions are not enough, and what cannot be fixed is
reported as it is."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely

from backend.planning.fleet_schedule import (
    Driver,
    closest_approach,
    motion,
    reversed_plan,
    schedule,
    timeline,
)
from backend.planning.types import Plan, Segment
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile

DEFAULT = plan_params(VehicleProfile())
HALF = max(abs(y) for _x, y in DEFAULT.footprint)  # the body's half width


def _line(y: float, x0: float, x1: float) -> Plan:
    coords = [(x, y) for x in np.linspace(x0, x1, 81)]
    return Plan(segments=[Segment(coords, "swath")], stats={"est_duration_s": abs(x1 - x0) / 1.5})


def _path(*points: tuple[float, float]) -> Plan:
    segments = [Segment([a, b], "swath") for a, b in itertools.pairwise(points)]
    length = sum(math.dist(a, b) for a, b in itertools.pairwise(points))
    return Plan(segments=segments, stats={"est_duration_s": length / 1.5})


def test_the_forecast_distance_is_between_body_outlines():
    side_by_side = [motion(_line(0.0, 0, 40), DEFAULT), motion(_line(20.0, 0, 40), DEFAULT)]
    assert closest_approach(side_by_side) == pytest.approx(20.0 - 2 * HALF, abs=0.05)
    # head on along one line: they meet when the outlines touch, whatever their speed
    head_on = [motion(_line(0.0, 0, 40), DEFAULT), motion(_line(0.0, 80, 40), DEFAULT)]
    assert closest_approach(head_on) < 1.0


def test_a_delayed_mower_stands_where_it_is_then_drives_to_its_start():
    m = motion(_line(0.0, 10, 40), DEFAULT, position=(10.0, -30.0), delay_s=20.0)
    assert np.allclose(m.xy[:20], (10.0, -30.0))
    assert m.begin == 0  # a mower whose place is known is on the field while it waits
    transit = m.xy[20 : 20 + 20]
    assert transit[-1][1] > transit[0][1]  # on its way north to the line's start
    start = len(m.xy) - len(timeline(_line(0.0, 10, 40), DEFAULT)[0])
    assert np.allclose(m.xy[start], (10.0, 0.0))
    assert start == 20 + math.ceil(30.0 / DEFAULT.speed_mps)
    # without a known place it is not on the field before it sets off
    assert motion(_line(0.0, 10, 40), DEFAULT, delay_s=20.0).begin == 20


def test_a_reversed_plan_drives_the_same_path_from_its_end():
    plan = _path((0, 0), (30, 0), (30, 10))
    back = reversed_plan(plan)
    assert [s.kind for s in back.segments] == ["swath", "swath"]
    assert np.allclose(back.segments[0].coords, [(30, 10), (30, 0)])
    assert np.allclose(back.segments[-1].coords[-1], (0, 0))
    assert all(s.direction == "forward" for s in back.segments)


def test_two_mowers_bound_for_one_spot_are_kept_apart_by_direction():
    # both would reach the shared end (40, 0) / (40, 3) at the same time; one driven backwards leaves it first
    region = shapely.box(-5, -10, 85, 15)
    a = Driver(DEFAULT, _line(0.0, 0, 40), region)
    b = Driver(DEFAULT, _line(3.0, 80, 40), region)
    assert closest_approach([motion(a.plan, DEFAULT), motion(b.plan, DEFAULT)]) < 5.0
    s = schedule([a, b], 5.0)
    assert s.safe and s.closest_approach_m >= 5.0
    assert any(s.reversed) and s.delays_s == [0.0, 0.0]
    assert s.makespan_s == pytest.approx(max(len(timeline(p, DEFAULT)[0]) for p in s.plans), abs=1.0)


def test_when_directions_cannot_help_one_mower_waits():
    # their paths cross where both are at the same time; no region given, so no reversing
    a = Driver(DEFAULT, _line(0.0, 0, 60))
    b = Driver(DEFAULT, _path((30.0, -30.0), (30.0, 40.0)))
    assert closest_approach([motion(a.plan, DEFAULT), motion(b.plan, DEFAULT)]) < 1.0
    s = schedule([a, b], 5.0)
    assert s.reversed == [False, False]
    assert s.safe, s
    assert max(s.delays_s) > 0 and min(s.delays_s) == 0.0
    # the one that waits sets off only once the other is far enough along
    waited = s.delays_s.index(max(s.delays_s))
    assert max(s.delays_s) >= 5.0
    assert s.makespan_s > s.plans[waited].stats["est_duration_s"]
    assert s.finish_s[waited] == pytest.approx(max(s.delays_s) + len(timeline(s.plans[waited], DEFAULT)[0]))


def test_what_cannot_be_fixed_is_reported():
    # both end a metre from where the other ends and stand there: no delay keeps them apart
    a = Driver(DEFAULT, _line(0.0, 0, 30))
    b = Driver(DEFAULT, _line(1.0, 60, 31))
    s = schedule([a, b], 5.0)
    assert not s.safe
    assert s.closest_approach_m is not None and s.closest_approach_m < 5.0


def test_a_safety_distance_must_be_a_number_of_metres():
    with pytest.raises(ValueError, match="safety distance"):
        schedule([Driver(DEFAULT, _line(0.0, 0, 40))], float("nan"))


def _slower(plan: Plan, factor: float) -> Plan:
    return Plan(segments=plan.segments, stats={"est_duration_s": plan.stats["est_duration_s"] * factor})


@pytest.mark.parametrize("pace", [0.95, 1.0, 1.15])
def test_the_delay_holds_when_both_mowers_run_slower_or_faster_than_forecast(pace):
    # two crossings a while apart: the waiting mower must pass the second after the other has left it
    a = Driver(DEFAULT, _path((0.0, 0.0), (60.0, 0.0), (60.0, 40.0)))
    b = Driver(DEFAULT, _path((30.0, -30.0), (30.0, 20.0), (90.0, 20.0)))
    s = schedule([a, b], 5.0)
    assert s.safe and max(s.delays_s) > 0
    driven = [
        motion(_slower(p, pace), DEFAULT, None, delay) for p, delay in zip(s.plans, s.delays_s, strict=True)
    ]
    assert closest_approach(driven) >= 5.0
