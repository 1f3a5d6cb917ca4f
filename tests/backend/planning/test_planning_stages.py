"""Each stage of the planner on its own."""

import itertools
import math

import numpy as np
import pytest
from shapely.geometry import LineString, Polygon

from backend.planning import PlanningError, PlanParams, plan_field
from backend.planning.clothoid import DEFAULT_SHARPNESS, sharpness_for
from backend.planning.decompose import Swath, build_cells, clip_to_safe
from backend.planning.geometry import SwathFrame
from backend.planning.headland import headland_loops, pass_region, reflex_corners
from backend.planning.metrics import covered_area, min_turn_radius
from backend.planning.patterns import skip_order
from backend.planning.route import MAX_REVERSE_M, Router
from backend.planning.swaths import boundary_edges, line_intervals, line_positions
from backend.planning.turns import Pose, dubins, k_turn, s_curve, s_curve_length
from backend.planning.types import Segment
from backend.planning.validate import check_field

R, W = 2.77, 1.2


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"cut_width_m": 0, "min_turn_radius_m": 1}, "cut width"),
        ({"cut_width_m": -1, "min_turn_radius_m": 1}, "cut width"),
        ({"cut_width_m": 1, "min_turn_radius_m": -0.1}, "turning radius"),
        ({"cut_width_m": float("nan"), "min_turn_radius_m": 1}, "finite"),
        ({"cut_width_m": 1, "min_turn_radius_m": float("inf")}, "finite"),
        ({"cut_width_m": 1, "min_turn_radius_m": 1, "pattern": "spiral"}, "pattern"),
        ({"cut_width_m": 1, "min_turn_radius_m": 1, "headland_passes": -1}, "headland"),
    ],
)
def test_params_reject_impossible_vehicles(kwargs, words):
    with pytest.raises(PlanningError, match=words):
        PlanParams(**kwargs)


def test_invalid_field_says_where():
    with pytest.raises(PlanningError, match=r"self-intersection at \(5, 5\)"):
        check_field(Polygon([(0, 0), (10, 10), (10, 0), (0, 10)]))


def test_eq4_puts_first_edge_on_y_axis_and_inverts(paper_field):
    pts = np.asarray(paper_field.exterior.coords)
    # first edge (0,0)->(0,50) is due north: bearing 0 puts it on the y' axis
    frame = SwathFrame(pts[0], 0.0)
    local = frame.to_local(pts)
    assert np.allclose(local[1], [0, 50])
    frame = SwathFrame(pts[0], 90.0)  # swaths due east: an east-going vector becomes +y'
    assert np.allclose(frame.to_local(np.array([10.0, 0.0])), [0, 10])
    assert np.allclose(frame.to_field(frame.to_local(pts)), pts)


def test_eq5_intersections_of_a_convex_polygon(paper_field):
    edges = boundary_edges(paper_field)
    (iv,) = line_intervals(edges, np.array([25.0]))
    # x = 25 meets (0,50)-(50,100) at y = 75 and (50,-50)-(0,0) at y = -25
    assert iv.ravel().tolist() == pytest.approx([-25.0, 75.0])


def test_line_through_a_hole_has_two_intervals(pond_field):
    (iv,) = line_intervals(boundary_edges(pond_field), np.array([50.0]))
    assert len(iv) == 2 and iv[0, 0] == pytest.approx(0) and iv[1, 1] == pytest.approx(60)


def test_lines_reach_both_extremes_so_no_last_swath_is_missing():
    region = Polygon([(0, 0), (10.1, 0), (10.1, 5), (0, 5)])
    xs = line_positions(region, W)
    assert xs[0] - W / 2 == pytest.approx(0) and xs[-1] + W / 2 == pytest.approx(10.1)
    assert np.diff(xs).max() <= W + 1e-9


def test_reflex_corners_of_an_l_and_of_a_hole(l_field, pond_field):
    v, _, _ = reflex_corners(l_field)
    assert v.tolist() == [[30.0, 30.0]]
    v, _, _ = reflex_corners(pond_field)
    assert len(v) == 4  # every corner of the pond


def test_headland_loops_are_drivable_and_inside(l_field):
    loops = headland_loops(l_field, W, R, 3)
    assert len(loops) == 3
    for i, pass_loops in enumerate(loops):
        for ring in pass_loops:
            seg = Segment(ring, "headland")
            assert min_turn_radius([seg]) >= R * 0.999
            d = (i + 0.5) * W
            assert l_field.exterior.distance(LineString(ring)) >= d - 1e-3


def test_headland_region_shrinks_to_nothing_in_a_tiny_field():
    assert pass_region(Polygon([(0, 0), (3, 0), (3, 3), (0, 3)]), 0.6, R).is_empty


def test_s_curve_shifts_one_width_with_radius_r():
    m = s_curve((0.0, 0.0, math.pi / 2), -W, R)
    end = m.points()[-1]
    assert end == pytest.approx([W, s_curve_length(W, R)])
    assert min_turn_radius([Segment(m.points(), "turn")]) >= R * 0.999
    back = s_curve((0.0, 0.0, math.pi / 2), W, R, "reverse")
    assert back.points()[-1] == pytest.approx([W, -s_curve_length(W, R)])


def _vertex_curvature(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc length and curvature (heading change over the mean adjacent chord) at every inner vertex."""
    d = np.diff(pts, axis=0)
    ln = np.hypot(d[:, 0], d[:, 1])
    turn = np.angle(np.exp(1j * np.diff(np.arctan2(d[:, 1], d[:, 0]))))
    return np.cumsum(ln)[:-1], turn / (0.5 * (ln[:-1] + ln[1:]))


def _steepest_curvature_change(pts: np.ndarray) -> float:
    """Largest change of curvature per metre between neighbouring vertices."""
    s, k = _vertex_curvature(pts)
    return float(np.max(np.abs(np.diff(k)) / np.diff(s)))


@pytest.mark.parametrize("lateral", [0.3, -W, 2 * W, 4 * R])
@pytest.mark.parametrize("direction", ["forward", "reverse"])
def test_s_curve_curvature_is_continuous_at_its_joins(lateral, direction):
    r = math.hypot(R, 0.8)
    sharp = sharpness_for(1.6, math.radians(40.0), 0.5)
    assert sharp == pytest.approx(DEFAULT_SHARPNESS)
    m = s_curve((0.0, 0.0, math.pi / 2), lateral, r, direction, sharp)
    pts = m.points()
    sign = 1.0 if direction == "forward" else -1.0
    assert pts[-1] == pytest.approx([-lateral * sign, sign * s_curve_length(lateral, r, sharp)], abs=1e-6)
    assert np.max(np.hypot(*np.diff(pts, axis=0).T)) <= 0.25
    assert min_turn_radius([Segment(pts, "turn", direction)]) >= r * 0.999
    # straight in, shift, straight out: the curvature ramps at the sharpness, nowhere jumps
    before = np.array([[0.0, -sign * 2.0], [0.0, -sign * 1.0]])
    after = pts[-1] + np.array([[0.0, sign * 1.0], [0.0, sign * 2.0]])
    joined = np.vstack([before, pts, after])
    assert _steepest_curvature_change(joined) <= 1.1 * sharp
    # the shift with arcs only jumps from straight to 1 / R within one sample
    arcs = s_curve((0.0, 0.0, math.pi / 2), lateral, r, direction).points()
    assert _steepest_curvature_change(np.vstack([before, arcs, arcs[-1] + after - pts[-1]])) > 3 * sharp


def test_round_trip_line_changes_have_continuous_curvature():
    field = Polygon([(0, 0), (30, 0), (30, 20), (0, 20)])
    plan = plan_field(field, PlanParams(W, R, pattern="round_trip"))
    segs = plan.segments[: plan.stats["cleanup_from_seq"]]
    shifts = 0
    for i, seg in enumerate(segs[1:-1], start=1):
        if seg.kind != "turn" or segs[i - 1].kind != "swath" or segs[i + 1].kind != "swath":
            continue  # a line change between two swaths; not a route's turn onto a headland loop
        # the shift with the straights it joins in the same direction of travel
        run = [seg.coords]
        if segs[i - 1].direction == seg.direction:
            run.insert(0, segs[i - 1].coords[-3:])
        if segs[i + 1].direction == seg.direction:
            run.append(segs[i + 1].coords[:3])
        pts = np.vstack(run)
        pts = pts[np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9])]
        if len(pts) > 3:
            assert _steepest_curvature_change(pts) <= 1.1 * DEFAULT_SHARPNESS
            shifts += 1
    assert shifts >= 10


def test_shift_sharpness_must_be_positive():
    with pytest.raises(PlanningError, match="sharpness"):
        PlanParams(W, R, shift_sharpness=0.0)


@pytest.mark.parametrize("goal", [(10.0, 5.0, 1.0), (8.0, 0.0, -math.pi / 2), (1.2, 0.0, -math.pi / 2)])
def test_dubins_reaches_the_goal_with_radius_r(goal):
    paths = dubins((0.0, 0.0, math.pi / 2), goal, R)
    assert paths
    pts = paths[0].points()
    assert pts[-1] == pytest.approx(goal[:2], abs=1e-6)
    assert min_turn_radius([Segment(pts, "turn")]) >= R * 0.999
    assert all(a.length <= b.length for a, b in itertools.pairwise(paths))


def test_a_goal_far_behind_is_reached_forward_not_by_reversing_all_the_way():
    start, goal = Pose(0.0, 0.0, 0.0), Pose(-60.0, 0.0, 0.0)  # 60 m straight behind, facing the same way

    def anywhere(pts):
        return True

    backwards = Router(anywhere, R, [], max_reverse=math.inf).direct(start, goal)
    assert backwards is not None and backwards.pieces[0][1] == "reverse"  # the shortest path
    m = Router(anywhere, R, []).direct(start, goal)
    assert m is not None and all(d == "forward" for _, d in m.pieces)
    near = Router(anywhere, R, []).direct(start, Pose(-6.0, 0.0, 0.0))  # a short back-up is still fine
    assert near is not None and near.pieces[0][1] == "reverse" and near.length <= MAX_REVERSE_M


def test_k_turn_reaches_the_neighbouring_line_reversed():
    m = k_turn((0.0, 0.0, math.pi / 2), -W, 0.0, R)
    assert m.cusps == 2
    assert m.points()[-1] == pytest.approx([W, 0.0], abs=1e-9)


def test_skip_order_keeps_turns_wider_than_2r():
    order = skip_order(24, 6)
    assert sorted(order) == list(range(24))
    jumps = [abs(b - a) for a, b in itertools.pairwise(order)]
    assert sum(j >= 5 for j in jumps) >= 20


def test_decomposition_splits_a_u_around_its_notch():
    def line(x, parts):
        return [Swath(x, a, b, a - 2, b + 2) for a, b in parts]

    notch = [(0, 10), (40, 50)]
    rows = [line(0, [(0, 50)]), line(1.2, notch), line(2.4, notch), line(3.6, [(0, 50)])]
    cells = build_cells(rows, min_overlap=3.4)
    assert len(cells) == 4
    assert sum(len(c.swaths) for c in cells) == 6


def test_clip_to_safe_drops_what_no_centre_reaches():
    out = clip_to_safe(0.0, np.array([[0.0, 10.0]]), np.array([[2.0, 8.0]]))
    assert [(s.a, s.b) for s in out] == [(2.0, 8.0)]
    assert clip_to_safe(0.0, np.array([[0.0, 1.0]]), np.array([[2.0, 8.0]])) == []


def test_coverage_sweep_of_two_touching_strips():
    field = Polygon([(0, 0), (2.4, 0), (2.4, 10), (0, 10)])
    segs = [Segment([(0.6, 0), (0.6, 10)], "swath"), Segment([(1.8, 10), (1.8, 0)], "swath", "reverse")]
    assert covered_area(segs, field, W) == pytest.approx(24.0, rel=1e-6)
    segs[1].cutting = False
    assert covered_area(segs, field, W) == pytest.approx(12.0, rel=1e-6)


def test_the_paper_field_file_is_the_paper_field_the_planner_is_tested_on(paper_field):
    """tests/fixtures/paper_field.geojson, the file users open, holds the same polygon as the code."""
    import json
    from pathlib import Path

    from shapely.geometry import shape

    doc = json.loads((Path(__file__).parents[2] / "fixtures" / "paper_field.geojson").read_text())
    assert shape(doc["geometry"]).equals(paper_field)
    assert paper_field.area == pytest.approx(doc["properties"]["area_m2"]) == 13_500.0
