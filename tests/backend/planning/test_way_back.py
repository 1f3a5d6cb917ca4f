"""The way back to a mission's start or a home point: planned round an exclusion zone that stands in the
way, inside the field with the whole body, never tighter than the turning radius, sampled every 0.25 m,
ending on the target; refused in words when there is no way."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Polygon

from backend.planning.footprint import sweep
from backend.planning.turns import Pose
from backend.planning.types import PlanningError, Segment
from backend.planning.vehicle import plan_params
from backend.planning.way_back import allowed_region, plan_way_back
from protocol.plan_format import read_plan
from protocol.vehicle import VehicleProfile

PARAMS = plan_params(VehicleProfile())
POND = Polygon([(15, 10), (25, 10), (25, 20), (15, 20)])
FIELD = Polygon([(0, 0), (40, 0), (40, 30), (0, 30)], [POND.exterior.coords])


def way_points(plan, direction: str | None = None) -> np.ndarray:
    """The way's points, or those of its pieces driven in ``direction``."""
    feats = [f for f in plan["features"] if direction in (None, f["properties"]["direction"])]
    pts = np.vstack([np.asarray(f["geometry"]["coordinates"], dtype=float) for f in feats])
    keep = np.concatenate(([True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9))
    return pts[keep]


def max_curvature(pts: np.ndarray) -> float:
    """The largest curvature of the circle through three consecutive points (Menger curvature)."""
    a, b, c = pts[:-2], pts[1:-1], pts[2:]
    cross = np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    sides = np.hypot(*(b - a).T) * np.hypot(*(c - b).T) * np.hypot(*(c - a).T)
    return float((2 * cross / sides).max())


def test_the_way_round_a_pond_keeps_the_body_in_the_field_and_the_turning_radius():
    start, target = Pose(33.0, 15.0, math.pi / 2), (6.0, 15.0)
    assert LineString([start[:2], target]).intersects(POND)  # the straight way would cross the pond
    way = plan_way_back(FIELD, PARAMS, start, target, heading=-math.pi / 2)
    plan = read_plan(way.plan)
    pts = way_points(plan)

    assert all(
        f["properties"]["kind"] == "transit" and not f["properties"]["cutting"] for f in plan["features"]
    )
    assert np.allclose(pts[0], start[:2]) and np.allclose(pts[-1], target)
    assert way.target.heading == pytest.approx(-math.pi / 2)  # it ends facing the way it was asked to
    assert np.hypot(*np.diff(pts, axis=0).T).max() <= 0.25
    assert max_curvature(pts) <= 1.0 / PARAMS.turn_radius * 1.01
    assert PARAMS.turn_radius >= VehicleProfile().min_turn_radius_m  # the rear axle's R, at the cutter
    assert not LineString(pts).intersects(POND)
    segments = [
        Segment(np.asarray(f["geometry"]["coordinates"]), "transit", "forward", False)
        for f in plan["features"]
    ]
    # the whole body, swept along the way as the rear axle drags it, stays in the field and off the pond
    assert sweep(segments, allowed_region(FIELD), PARAMS, set()).violations == 0
    assert sweep(segments, FIELD.buffer(0.5), PARAMS, set()).violations == 0
    assert way.length_m == pytest.approx(LineString(pts).length, rel=1e-6)
    assert way.plan["stats"]["path_length_m"] == pytest.approx(way.length_m, abs=1e-3)


def test_a_mower_facing_the_boundary_backs_up_before_it_turns():
    start = Pose(37.5, 27.5, 0.0)  # 2.5 m from the east edge and the north edge, facing east: no room ahead
    way = plan_way_back(FIELD, PARAMS, start, (5.0, 15.0), heading=-math.pi / 2)
    features = read_plan(way.plan)["features"]
    first = features[0]
    assert first["properties"]["direction"] == "reverse"
    assert all(f["properties"]["direction"] == "forward" for f in features[1:])
    # straight back along its heading, then forward on the turning radius
    back = np.asarray(first["geometry"]["coordinates"])
    assert np.allclose(back[:, 1], 27.5) and back[-1, 0] < 37.5
    # the forward pieces, from the cusp on (at the cusp the mower stands and the direction changes)
    assert max_curvature(way_points(way.plan, "forward")) <= 1.0 / PARAMS.turn_radius * 1.01
    segments = [
        Segment(np.asarray(f["geometry"]["coordinates"]), "transit", f["properties"]["direction"], False)
        for f in features
    ]
    assert sweep(segments, allowed_region(FIELD), PARAMS, set()).violations == 0


def test_without_a_heading_the_shortest_way_to_the_point_is_taken():
    way = plan_way_back(FIELD, PARAMS, Pose(33.0, 5.0, math.pi), (6.0, 5.0))
    pts = way_points(way.plan)
    # straight along the south side: barely longer than the distance itself
    assert way.length_m < 27.0 * 1.05
    assert max_curvature(pts) <= 1.0 / PARAMS.turn_radius * 1.01


def test_a_target_in_a_closed_off_corner_is_refused_in_words():
    walled = Polygon([(0, 0), (40, 0), (40, 30), (0, 30)], [[(2, 2), (12, 2), (12, 12), (2, 12)]])
    with pytest.raises(PlanningError, match="does not fit inside the field at the target"):
        plan_way_back(walled, PARAMS, Pose(30.0, 20.0, 0.0), (7.0, 7.0))


def test_no_room_to_turn_is_refused_in_words():
    # a corridor 3 m wide: the body fits, but facing east it cannot turn round to reach a point behind it
    corridor = Polygon([(0, 0), (60, 0), (60, 3), (0, 3)])
    with pytest.raises(PlanningError, match="no way inside the field"):
        plan_way_back(corridor, PARAMS, Pose(40.0, 1.5, 0.0), (10.0, 1.5), heading=0.0)


def test_a_mower_standing_half_out_of_the_field_is_told_to_be_driven_in():
    with pytest.raises(PlanningError, match="drive it into the field by hand"):
        plan_way_back(FIELD, PARAMS, Pose(39.5, 5.0, 0.0), (6.0, 5.0))


def test_the_allowed_region_grows_the_field_and_every_zone():
    region = allowed_region(FIELD)
    assert region.contains(shapely.Point(40.2, 15.0))
    assert not region.contains(shapely.Point(25.2, 15.0))  # 0.2 m from the pond: too near
