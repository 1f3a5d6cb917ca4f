"""Whole plans: the hard constraints, coverage, the output format and the CLI."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, note, settings
from hypothesis import strategies as st
from shapely import wkt
from shapely.geometry import Polygon
from shapely.geometry import box as shp_box

from backend.planning import PlanningError, PlanParams, plan_field
from backend.planning.cleanup import MAX_REVERSE_IN_M
from backend.planning.cli import main
from backend.planning.metrics import check_constraints
from backend.planning.sample_fields import seam_field

W, R = 1.2, 2.77


def assert_drivable(plan, field, w=W, r=R):
    c = check_constraints(plan.segments, field, w, r, plan.exempt)
    assert c["ok"], c
    assert plan.stats["unresolved_transits"] == 0


@pytest.mark.parametrize("pattern", ["round_trip", "boustrophedon"])
def test_paper_field_is_drivable_and_nearly_all_mowed(paper_field, pattern):
    plan = plan_field(paper_field, PlanParams(W, R, pattern=pattern))
    assert_drivable(plan, paper_field)
    assert plan.stats["predicted_missed_fraction"] < 0.005  # the paper left 7.15 %
    assert plan.stats["pattern"] == pattern


def test_round_trip_alternates_forward_and_reverse_without_u_turns(paper_field):
    plan = plan_field(paper_field, PlanParams(W, R, pattern="round_trip", headland_passes=0, angle_deg=0))
    pattern = plan.segments[: plan.stats["cleanup_from_seq"]]  # the cleanup passes come last, any way round
    swaths = [s for s in pattern if s.kind == "swath"]
    assert {s.direction for s in swaths} == {"forward", "reverse"}
    # the mower always faces the same way: forward swaths go one way, reverse swaths the same heading
    for s in swaths:
        dy = s.coords[-1][1] - s.coords[0][1]
        assert (dy > 0) == (s.direction == "forward")
    assert plan.stats["reversals"] >= len(swaths) - 1
    assert_drivable(plan, paper_field)


def test_stats_and_feature_collection_follow_the_contract(paper_field):
    plan = plan_field(paper_field, PlanParams(W, R))
    keys = {
        "path_length_m",
        "cutting_length_m",
        "swaths",
        "turns",
        "reversals",
        "est_duration_s",
        "predicted_missed_fraction",
        "angle_deg",
        "planning_seconds",
        "pattern",
        "headland_passes",
        "field_area_m2",
    }
    assert keys <= plan.stats.keys()
    fc = plan.to_feature_collection()
    assert fc["type"] == "FeatureCollection" and fc["stats"] == plan.stats
    seqs = [f["properties"]["seq"] for f in fc["features"]]
    assert seqs == list(range(len(seqs)))
    for f in fc["features"]:
        assert f["geometry"]["type"] == "LineString"
        assert f["properties"]["kind"] in {"swath", "headland", "turn", "transit"}
        assert f["properties"]["direction"] in {"forward", "reverse"}
    json.dumps(fc)
    moved = plan.to_feature_collection(lambda c: [(x + 1000, y) for x, y in c])
    assert moved["features"][0]["geometry"]["coordinates"][0][0] == pytest.approx(
        fc["features"][0]["geometry"]["coordinates"][0][0] + 1000
    )


def test_given_angle_is_used_and_plan_is_deterministic(paper_field):
    a = plan_field(paper_field, PlanParams(W, R, angle_deg=30.0))
    b = plan_field(paper_field, PlanParams(W, R, angle_deg=30.0))
    assert a.stats["angle_deg"] == 30.0
    assert [s.coords.tolist() for s in a.segments] == [s.coords.tolist() for s in b.segments]


@pytest.mark.parametrize("pattern", ["round_trip", "boustrophedon"])
def test_l_field_and_pond_field_keep_every_constraint(l_field, pond_field, pattern):
    for field in (l_field, pond_field):
        plan = plan_field(field, PlanParams(W, R, pattern=pattern))
        assert_drivable(plan, field)
        assert plan.stats["predicted_missed_fraction"] < 0.03


def test_no_segment_enters_the_pond(pond_field):
    plan = plan_field(pond_field, PlanParams(W, R))
    pond = Polygon(pond_field.interiors[0])
    for s in plan.segments:
        from shapely.geometry import LineString

        assert LineString(s.coords).buffer(W / 2 - 1e-3).intersection(pond).area == pytest.approx(0, abs=1e-6)


def test_narrow_and_tiny_fields_are_explained():
    with pytest.raises(PlanningError, match="too narrow"):
        plan_field(shp_box(0, 0, 30, 1.0), PlanParams(W, R))
    with pytest.raises(PlanningError, match="too small"):
        plan_field(shp_box(0, 0, 3, 3), PlanParams(W, R))


def test_multipolygon_plans_every_part():
    from shapely.geometry import MultiPolygon

    field = MultiPolygon([shp_box(0, 0, 40, 30), shp_box(60, 0, 100, 30)])
    plan = plan_field(field, PlanParams(W, R))
    assert plan.stats["predicted_missed_fraction"] < 0.03
    assert_drivable(plan, field)


def _mm(xy):
    return (round(xy[0], 3), round(xy[1], 3))


@st.composite
def fields(draw):
    """Star-shaped polygons (possibly non-convex) of 40-120 m with up to two rectangular ponds,
    surveyed to the millimetre."""
    n = draw(st.integers(4, 9))
    angles = sorted(draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n, unique=True)))
    if max(b - a for a, b in zip(angles, [*angles[1:], angles[0] + 2 * math.pi], strict=True)) > 2.5:
        angles = [i * 2 * math.pi / n for i in range(n)]
    radii = draw(st.lists(st.floats(30, 60), min_size=n, max_size=n))
    poly = Polygon([_mm((r * math.cos(a), r * math.sin(a))) for a, r in zip(angles, radii, strict=True)])
    assume(poly.is_valid)  # vertices a millimetre apart in angle can fold the ring onto itself
    holes = []
    for _ in range(draw(st.integers(0, 2))):
        cx, cy = draw(st.floats(-15, 15)), draw(st.floats(-15, 15))
        s = draw(st.floats(2, 6))
        hole = Polygon([_mm(c) for c in shp_box(cx - s, cy - s, cx + s, cy + s).exterior.coords])
        if poly.buffer(-12).contains(hole) and all(hole.distance(h) > 12 for h in holes):
            holes.append(hole)
    return Polygon(poly.exterior.coords, [h.exterior.coords for h in holes])


#: Fields on which wider random runs once failed, each with the pattern and what went wrong.
REGRESSIONS = [
    # GEOS left 0.1 mm zigzags in an opened headland region; taken for corners, the bites there tore the
    # loop apart and left kinks with radii down to 0.3 m
    (
        "POLYGON ((46.276 -19.946, -1.813 -43.538, -51.938 6.41, -36.224 38.477, 10.894 40.445, "
        "31.038 32.975, 32.97 0, 35.332 0, 46.276 -19.946), (12.494 15.567, 0.56 15.567, 0.56 3.632, "
        "12.494 3.632, 12.494 15.567))",
        "round_trip",
    ),
    (
        "POLYGON ((19.317 -33.458, -20.786 -36.003, -37.526 0, -24.683 42.752, 18.763 32.498, "
        "57.572 0, 19.317 -33.458), (-8.716 5.39, -14.106 5.39, -14.106 0, -8.716 0, -8.716 5.39))",
        "boustrophedon",
    ),
    (
        "POLYGON ((23.143 -40.086, -15.745 -27.271, -53.335 0, -30 51.962, 15.745 27.271, 49.549 0, "
        "23.143 -40.086), (17.73 5, 7.73 5, 7.73 -5, 17.73 -5, 17.73 5))",
        "boustrophedon",
    ),
    (
        "POLYGON ((-47.279 -36.525, -32.484 -14.46, -38.594 35.529, -12.263 31.817, -11.495 33.648, "
        "46.306 18.21, 52.806 0, 53.038 0, -47.279 -36.525))",
        "round_trip",
    ),
    # a loop left from a point on one of its sampled curves, where the transit's radius-R arc began:
    # 2.59 m over half a metre
    (
        "POLYGON ((57.1 0, 22.981 19.284, 5.209 29.544, -25.528 44.216, -28.191 10.261, -41.131 -14.97, "
        "-18.461 -31.975, 6.927 -39.283, 22.981 -19.284, 57.1 0), (2 9, 2 13, -2 13, -2 9, 2 9), "
        "(4.25 -15.5, 4.25 -7, -4.25 -7, -4.25 -15.5, 4.25 -15.5))",
        "boustrophedon",
    ),
    # a U-turn slid back along a short next line landed past its far end: the swath then ran back the
    # way the turn came, a 180 degree kink
    (
        "POLYGON ((30.865 0.043, 58.194 7.111, 30.181 6.462, 29.629 13.955, 33.608 23.919, "
        "-34.053 19.529, -6.297 -32.14, 30.672 0, 30.865 0.043))",
        "boustrophedon",
    ),
    # where two arcs of a headland loop were cut against each other a 0.28 m chord remained on the curve
    (
        "POLYGON ((46.986 0, 49.353 0, 26.614 32.744, 22.519 44.244, -13.193 38.617, -47.859 33.993, "
        "-18.24 -46.21, 14.349 -40.382, 46.986 0))",
        "boustrophedon",
    ),
    # a 28 m spike narrower than the loops' turning circle, cut off by the loops at its mouth and eroded
    # out of the swath region: 5.4 % of the field left uncut
    (
        "POLYGON ((43.005 0.059, 58.194 7.111, 30.181 6.462, 29.629 13.955, 33.608 23.919, "
        "-34.053 19.529, -10.331 -52.732, 30.672 0, 43.005 0.059))",
        "boustrophedon",
    ),
    # the first cell mowed was a single swath in an acute corner; from its end nothing else could be
    # reached and the field was reported too narrow to reach
    (
        "POLYGON ((41.026 0, 43.327 20.668, 47.93 26.184, -41.629 40.218, 6.346 -42.367, 30.314 -32.937, "
        "41.026 0))",
        "boustrophedon",
    ),
    # mowed its way into a spike with no road in reach and stayed there: every later cell unreachable,
    # 17 % of the field left uncut
    (
        "POLYGON ((59.207 0, 1.78 29.947, -5.835 56.527, -4.21 32.564, -35.071 1.107, -27.256 -53.452, "
        "-0.395 -51.312, 44.77 -7.684, 35.035 -0.641, 59.207 0))",
        "round_trip",
    ),
]

settings.register_profile(
    "wide", max_examples=1000, deadline=None, derandomize=False, suppress_health_check=list(HealthCheck)
)
WIDE = os.environ.get("HYPOTHESIS_PROFILE") == "wide"
#: CI runs ten derandomized examples; HYPOTHESIS_PROFILE=wide runs a thousand fresh ones (about an hour)
RANDOM_FIELDS = (
    settings.get_profile("wide")
    if WIDE
    else settings(
        max_examples=10, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
    )
)


def _regression_examples(test):
    # each is kept for what once went wrong on it (an undrivable or a half-mowed plan), not for determinism,
    # which the drawn fields check: planned once
    for text, pattern in REGRESSIONS:
        test = example(field=wkt.loads(text), pattern=pattern, replan=False)(test)
    return test


@pytest.mark.timeout(0 if WIDE else 300)
@RANDOM_FIELDS
@given(field=fields(), pattern=st.sampled_from(["round_trip", "boustrophedon"]), replan=st.just(True))
@_regression_examples
def test_random_fields_keep_constraints_and_coverage(field, pattern, replan):
    note(field.wkt)
    params = PlanParams(W, R, pattern=pattern)
    plan = plan_field(field, params)
    assert_drivable(plan, field)
    assert plan.stats["predicted_missed_fraction"] < 0.05
    if replan:  # the same field planned again gives the same plan
        again = plan_field(field, params)
        assert [s.coords.tolist() for s in again.segments] == [s.coords.tolist() for s in plan.segments]


def test_a_swath_ending_at_a_slit_tip_is_entered_from_its_other_end():
    """A 1 mm wide slit 23 m into the field: the swath that ends at its rounded tip cannot be lined up
    on from there, so the cell is started from another corner instead of being left unmowed."""
    field = wkt.loads(
        "POLYGON ((58.023 0, 36.28 0.001, 59.476 0.002, 0.894 52.879, -49.253 12.321, 10.034 -58.623, "
        "58.023 0))"
    )
    plan = plan_field(field, PlanParams(W, R, pattern="round_trip", angle_deg=140.0))
    assert_drivable(plan, field)
    assert plan.stats["predicted_missed_fraction"] < 0.016


def test_a_field_valid_only_by_a_spike_without_width_is_refused():
    # the ring runs out to (58.02, 0), back to (36.28, 0) and out again: a spike a few atoms wide
    field = Polygon(
        [
            (58.0228, 3e-298),
            (36.2804, 1.5e-238),
            (59.4755, 9e-181),
            (0.894, 52.879),
            (-49.253, 12.321),
            (10.034, -58.623),
        ]
    )
    assert field.is_valid
    with pytest.raises(PlanningError, match=r"folds back onto itself.*\(58\.0228, 0\)"):
        plan_field(field, PlanParams(W, R))


def test_cli_local_prints_stats_and_writes_plan(tmp_path, capsys):
    src = tmp_path / "f.geojson"
    src.write_text(json.dumps({"type": "Feature", "geometry": shp_box(0, 0, 40, 30).__geo_interface__}))
    out = tmp_path / "plan.geojson"
    rc = main([str(src), "--cut-width", "1.2", "--min-turn-radius", "2.77", "--local", "--out", str(out)])
    assert rc == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["swaths"] > 0 and 0 <= stats["predicted_missed_fraction"] < 0.05
    fc = json.loads(out.read_text())
    assert fc["features"] and fc["stats"]["swaths"] == stats["swaths"]


def test_cli_wgs84_round_trips_through_the_local_frame(tmp_path):
    from protocol.geo import LocalFrame

    frame = LocalFrame(8.5, 47.3)
    ring = frame.coords_to_wgs84(list(shp_box(0, 0, 40, 30).exterior.coords))
    src = tmp_path / "f.geojson"
    src.write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {},
                        "geometry": {"type": "Polygon", "coordinates": [ring]},
                    }
                ],
            }
        )
    )
    out = tmp_path / "plan.geojson"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "backend.cli",
            "plan",
            str(src),
            "--cut-width",
            "1.2",
            "--min-turn-radius",
            "2.77",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    stats = json.loads(proc.stdout)
    assert stats["field_area_m2"] == pytest.approx(1200, rel=1e-3)
    lon, lat = json.loads(out.read_text())["features"][0]["geometry"]["coordinates"][0]
    assert 8.49 < lon < 8.51 and 47.29 < lat < 47.31


@pytest.mark.parametrize(
    "doc, args, words",
    [
        (
            {"type": "Polygon", "coordinates": [[[0, 0], [10, 10], [10, 0], [0, 10], [0, 0]]]},
            [],
            "self-intersection",
        ),
        ({"type": "Point", "coordinates": [0, 0]}, [], "Polygon"),
        (
            {"type": "Polygon", "coordinates": [[[0, 0], [40, 0], [40, 30], [0, 0]]]},
            ["--angle", "north"],
            "angle",
        ),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, doc, args, words):
    src = tmp_path / "f.geojson"
    src.write_text(json.dumps(doc))
    rc = main([str(src), "--cut-width", "1.2", "--min-turn-radius", "2.77", "--local", *args])
    err = capsys.readouterr().err
    assert rc == 2 and words in err and err.count("\n") == 1


def test_cli_rejects_non_positive_width(tmp_path, capsys):
    src = tmp_path / "f.geojson"
    src.write_text(json.dumps(shp_box(0, 0, 40, 30).__geo_interface__))
    assert main([str(src), "--cut-width", "0", "--min-turn-radius", "2.77", "--local"]) == 2
    assert "cut width" in capsys.readouterr().err


def _reverse_shifts(plan):
    """Reverse line changes of a round trip: a straight backed up along the line, then the S-shift."""
    return [s for s in plan.segments if s.kind == "turn" and s.direction == "reverse"]


def _straight_run_in(coords) -> float:
    """Length from the start of a polyline until its heading first changes."""
    d = np.diff(coords, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    turned = np.abs(np.angle(np.exp(1j * (h - h[0])))) > 1e-6
    ln = np.hypot(d[:, 0], d[:, 1])
    return float(ln[: int(np.argmax(turned)) if turned.any() else len(ln)].sum())


def test_reverse_lead_backs_up_straight_before_every_reverse_s_shift(paper_field):
    plain = plan_field(paper_field, PlanParams(W, R, pattern="round_trip", reverse_lead_m=0.0))
    assert min(_straight_run_in(s.coords) for s in _reverse_shifts(plain)) < 0.5
    plan = plan_field(paper_field, PlanParams(W, R, pattern="round_trip", reverse_lead_m=2.0))
    shifts = _reverse_shifts(plan)
    assert len(shifts) > 40
    assert min(_straight_run_in(s.coords) for s in shifts) >= 2.0 - 1e-6
    assert_drivable(plan, paper_field)
    assert plan.stats["predicted_missed_fraction"] < 0.003


def test_reference_offset_widens_every_curve_to_the_cutter_radius(paper_field):
    at_cutter = math.hypot(R, 0.8)
    axle = plan_field(paper_field, PlanParams(W, R, reference_offset_m=0.0))
    assert not check_constraints(axle.segments, paper_field, W, at_cutter, axle.exempt)["ok"]
    plan = plan_field(paper_field, PlanParams(W, R))  # the default offset is the tracker's 0.8 m
    assert plan.stats["planned_turn_radius_m"] == pytest.approx(at_cutter)
    assert_drivable(plan, paper_field, r=at_cutter)


@pytest.mark.parametrize("name", ["reference_offset_m", "reverse_lead_m"])
def test_negative_tracker_options_are_refused(name):
    with pytest.raises(PlanningError, match="must not be negative"):
        PlanParams(W, R, **{name: -0.1})


def test_the_arms_of_an_l_get_their_own_swath_angle(l_field):
    one = plan_field(l_field, PlanParams(W, R, per_cell_angles=False))
    own = plan_field(l_field, PlanParams(W, R))

    assert len(_bearings(one)) == 1 and len(_bearings(own)) == 2
    assert_drivable(own, l_field)
    assert own.stats["predicted_missed_fraction"] < one.stats["predicted_missed_fraction"]


def _bearings(plan, min_length: float = 10.0) -> dict[int, int]:
    """Swaths of the pattern (not the cleanup's, nor the corner detours') per compass bearing, in whole
    degrees."""
    out: dict[int, int] = {}
    detours = set(plan.stats["corner_detour_seqs"])
    for i, s in enumerate(plan.segments[: plan.stats["cleanup_from_seq"]]):
        if s.kind == "swath" and s.length > min_length and i not in detours:
            d = s.coords[-1] - s.coords[0]
            b = round(math.degrees(math.atan2(d[0], d[1])) % 180.0) % 180
            out[b] = out.get(b, 0) + 1
    return out


def test_the_seam_between_two_arms_at_their_own_angles_is_mowed():
    field = seam_field()
    plan = plan_field(field, PlanParams(W, R))
    long_runs = {b: n for b, n in _bearings(plan, 30.0).items() if n >= 15}
    assert len(long_runs) == 2, long_runs  # each arm at its own angle: the patterns meet at a seam
    assert_drivable(plan, field)
    assert plan.stats["predicted_missed_fraction"] <= 0.003
    assert all(r["area_m2"] <= 1.0 for r in plan.stats["unmowed_regions"])


def test_transits_across_the_field_are_driven_forward(paper_field):
    plan = plan_field(paper_field, PlanParams(W, R))
    # the cleanup drives from the end of the last headland pass to the corners it left: forward, with
    # reversing kept to backing out of a corner and lining up on the next edge
    start = plan.stats["cleanup_from_seq"] or len(plan.segments)
    back = [s.length for s in plan.segments[start:] if s.direction == "reverse" and not s.cutting]
    assert max(back, default=0.0) <= MAX_REVERSE_IN_M + 1e-6


@st.composite
def lobed_fields(draw):
    """Fairway-like fields: a rounded outline of 60-120 vertices, 50-90 m across, swelling into two or
    three lobes, with a pair of elliptic bunkers 2.5-4 m apart inside, 3-10 m from the edge (somewhere
    on a line from the centre towards a lobe, or the other way)."""
    n = draw(st.integers(60, 120))
    r0 = draw(st.floats(25, 45))
    lobe = st.tuples(st.floats(0, 2 * math.pi), st.floats(0.15, 0.45))
    lobes = draw(st.lists(lobe, min_size=2, max_size=3))
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    r = r0 * (1 + sum(h * np.exp(-(((np.angle(np.exp(1j * (t - c)))) / 0.45) ** 2)) for c, h in lobes))
    poly = Polygon([_mm(xy) for xy in zip(r * np.cos(t), r * np.sin(t), strict=True)])
    assume(poly.is_valid)
    a, b = draw(st.floats(2.0, 4.0)), draw(st.floats(1.5, 2.5))
    gap = draw(st.floats(2.5, 4.0))
    rot = draw(st.floats(0, math.pi))
    u = np.array([math.cos(rot), math.sin(rot)])
    e = np.linspace(0, 2 * math.pi, 20, endpoint=False)
    ring = np.column_stack([a * np.cos(e), b * np.sin(e)]) @ np.array([[u[0], u[1]], [-u[1], u[0]]])
    half = a + gap / 2  # along u, the ellipses' tips are ``gap`` apart
    toward = draw(st.sampled_from([c for c, _ in lobes] + [c + math.pi for c, _ in lobes]))
    reach = draw(st.floats(0.0, 0.8)) * r0
    centre = reach * np.array([math.cos(toward), math.sin(toward)])
    holes = [Polygon([_mm(centre + p + side * half * u) for p in ring]) for side in (-1.0, 1.0)]
    inset = draw(st.floats(3.0, 10.0))
    assume(all(poly.buffer(-inset).contains(h) for h in holes))
    return Polygon(poly.exterior.coords, [h.exterior.coords for h in holes])


LOBED_FIELDS = (
    settings.get_profile("wide")
    if WIDE
    else settings(max_examples=3, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
)


@pytest.mark.timeout(0 if WIDE else 300)
@LOBED_FIELDS
@given(field=lobed_fields())
def test_fields_with_lobes_and_close_bunkers_are_mowed_but_for_one_percent(field):
    note(field.wkt)
    plan = plan_field(field, PlanParams(W, R))
    assert_drivable(plan, field)
    assert plan.stats["predicted_missed_fraction"] <= 0.01
