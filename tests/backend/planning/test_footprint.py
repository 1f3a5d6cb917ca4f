"""The whole vehicle is the footprint: the body outline swept along every plan stays in the field."""

import json
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, note
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon, box, mapping

from backend.planning import PlanningError, PlanParams, Segment, plan_field
from backend.planning.cli import main as plan_main
from backend.planning.footprint import sweep
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile, tractrix
from protocol.vehicle import box as outline_box
from tests.backend.planning.test_planning_plans import RANDOM_FIELDS, WIDE, fields


@st.composite
def vehicles(draw) -> VehicleProfile:
    """Decks of 1.2 to 2.4 m, bodies wider or narrower than the deck, overhangs front and rear."""
    w = draw(st.sampled_from([1.2, 1.8, 2.4]))
    half = draw(st.floats(0.75, 1.3))
    return VehicleProfile(
        cut_width_m=w,
        cutter_offset_m=draw(st.floats(0.0, 1.2)),
        footprint=outline_box(-draw(st.floats(0.1, 0.6)), draw(st.floats(2.0, 2.8)), max(half, w / 2)),
    )


def body_outlines(plan, vehicle: VehicleProfile, step: float = 0.1) -> list[Polygon]:
    """The body placed every ``step`` metres along the plan, its pose worked out independently of the
    planner's check: the cutter path densified, the rear axle dragged behind it (forward) or pushed
    ahead of it (reverse, integrated backwards), the outline placed on the body axis."""
    d = vehicle.cutter_offset_m
    pts = vehicle.outline()
    out = []
    for i, seg in enumerate(plan.segments):
        if i in plan.exempt or len(seg.coords) < 2:
            continue
        line = LineString(seg.coords)
        n = max(2, math.ceil(line.length / step) + 1)
        stations = shapely.line_interpolate_point(line, np.linspace(0, 1, n), normalized=True)
        cutter = shapely.get_coordinates(stations)
        if d > 0:
            fwd = seg.direction == "forward"
            c = cutter if fwd else cutter[::-1]
            rear, station = tractrix(c, d, (c[1] - c[0]) / np.hypot(*(c[1] - c[0])), step)
            s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(c, axis=0).T))))
            tip = np.column_stack([np.interp(station, s, c[:, 0]), np.interp(station, s, c[:, 1])])
            heading = tip - rear
        else:
            rear = cutter
            heading = np.vstack([np.diff(cutter, axis=0), cutter[-1:] - cutter[-2:-1]])
            heading *= 1 if seg.direction == "forward" else -1
        yaw = np.arctan2(heading[:, 1], heading[:, 0])
        # the outline at every pose at once: rotated by the yaw, moved to the rear axle (one shapely call)
        ca, sa = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        px, py = np.asarray(pts, dtype=float).T
        ring = np.stack([rear[:, :1] + ca * px - sa * py, rear[:, 1:] + sa * px + ca * py], axis=-1)
        out.extend(shapely.polygons(ring))
    return out


@pytest.mark.timeout(0 if WIDE else 600)
@RANDOM_FIELDS
@given(field=fields(), vehicle=vehicles())
def test_random_fields_keep_the_whole_body_inside(field, vehicle):
    note(field.wkt)
    note(vehicle.model_dump_json())
    try:
        plan = plan_field(field, plan_params(vehicle))
    except PlanningError as exc:  # a field too small for this body is refused, with the reason
        assert "body" in str(exc) or "narrow" in str(exc) or "small" in str(exc), exc
        return
    assert plan.stats["violations"] == 0
    # the first segment of a leg starts where the previous one left the body (within a settling of the
    # tractrix), so the independent placement is checked with a tolerance of a few centimetres
    allowed = field.buffer(0.05)
    shapely.prepare(allowed)
    bodies = body_outlines(plan, vehicle)
    outside = [b for b, inside in zip(bodies, shapely.contains(allowed, bodies), strict=True) if not inside]
    assert not outside, f"{len(outside)} body poses leave the field, e.g. at {outside[0].centroid}"
    clearance = shapely.distance(field.boundary, bodies).min()
    assert plan.stats["body_clearance_m"] >= 0 and abs(plan.stats["body_clearance_m"] - clearance) < 0.1
    regions = plan.stats["unmowed_regions"]
    assert all(r["area_m2"] > 0 and r["reason"] for r in regions)
    assert sum(r["area_m2"] for r in regions) <= plan.stats["missed_area_m2"] + 1e-6


def test_a_pocket_behind_a_gap_narrower_than_the_body_is_left_unmowed_and_named():
    """A 20 x 15 m pocket joined to the lawn by a 1.5 m neck: the 1.2 m deck would fit through it, the
    1.6 m body does not, so the pocket is left unmowed, and the stats say so."""
    lawn = box(0, 0, 60, 40).union(box(60, 19.25, 66, 20.75)).union(box(66, 12, 86, 27))
    vehicle = VehicleProfile()
    plan = plan_field(lawn, plan_params(vehicle))
    pocket = box(66, 12, 86, 27)
    bodies = body_outlines(plan, vehicle)
    assert (shapely.area(shapely.intersection(bodies, pocket)) < 1e-6).all()
    gap = [r for r in plan.stats["unmowed_regions"] if "gap narrower than the mower" in r["reason"]]
    assert gap and gap[0]["area_m2"] > 0.9 * pocket.area


def test_a_deck_only_plan_is_checked_for_the_deck_alone():
    plan = plan_field(box(0, 0, 50, 30), PlanParams(1.2, 2.77))
    assert plan.stats["body_margin_m"] == 0 and plan.stats["violations"] == 0
    assert plan.stats["constraints"]["ok"]


def test_the_sweep_names_where_the_body_leaves_the_field():
    field = box(0, 0, 30, 20)
    params = plan_params(VehicleProfile())
    inside = Segment(np.array([(3.0, 10.0), (20.0, 10.0)]), "swath")
    assert sweep([inside], field, params, set()).violations == 0
    # the cutter stops 1 m from the edge; the body's nose, 1.2 m ahead of it, is 0.2 m past the edge
    out = Segment(np.array([(3.0, 10.0), (29.0, 10.0)]), "transit", cutting=False)
    result = sweep([out], field, params, set())
    assert result.violations == 1
    segment, (x, _y), depth = result.worst
    assert segment == 0 and x > 30 and depth == pytest.approx(0.2, abs=0.01)


def test_the_plan_command_plans_for_a_profile_file(tmp_path, capsys):
    field = tmp_path / "field.geojson"
    field.write_text(json.dumps(mapping(box(0, 0, 50, 30))))
    profile = tmp_path / "mower.toml"
    profile.write_text("[vehicle]\ncut_width_m = 1.2\ncutter_offset_m = 0.8\n")
    assert plan_main([str(field), "--local", "--vehicle", str(profile)]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["cut_width_m"] == 1.2 and stats["violations"] == 0 and stats["body_margin_m"] > 0
    profile.write_text("[vehicle]\nmax_steer_deg = 30\nmin_turn_radius_m = 1\n")
    assert plan_main([str(field), "--local", "--vehicle", str(profile)]) == 2
    assert "tighter than the steering allows" in capsys.readouterr().err


def test_a_body_wider_than_its_deck_mows_along_the_edges_and_names_the_strip_it_cannot_reach():
    """The default mower's body is 1.6 m wide over a 1.2 m deck: turning, the cutter keeps 1.45 m from
    the edge, so without passes along the edges a 40 x 25 m lawn keeps an uncut band of 11 %. Driven
    straight along each edge, the body touches it and the cutter's side comes to 0.2 m from it; only
    that strip and the corners the body's nose and tail keep the cutter out of are left, and named."""
    lawn = box(0, 0, 40, 25)
    vehicle = VehicleProfile()
    plan = plan_field(lawn, plan_params(vehicle))
    stats = plan.stats
    assert stats.get("edge_passes", 0) >= 4 and stats["violations"] == 0 and stats["constraints"]["ok"]
    assert stats["predicted_missed_fraction"] < 0.04
    bodies = body_outlines(plan, vehicle)
    assert shapely.contains(lawn.buffer(0.05), bodies).all()
    clearance = shapely.distance(lawn.boundary, bodies).min()
    assert abs(stats["body_clearance_m"] - clearance) < 0.1  # the figures are those of the final route
    assert stats["path_length_m"] == pytest.approx(sum(s.length for s in plan.segments))
    # what the cutter sweeps: the band from 0.3 m to 1.5 m off each edge is mowed, corners aside
    cut = shapely.union_all(
        [LineString(s.coords).buffer(0.6, cap_style="flat") for s in plan.segments if s.cutting]
    )
    band = lawn.buffer(-0.3, join_style="mitre").difference(lawn.buffer(-1.5, join_style="mitre"))
    corners = shapely.union_all([shapely.Point(x, y).buffer(3.0) for x in (0, 40) for y in (0, 25)])
    assert band.difference(corners).difference(cut).area < 1.0
    strip = [r for r in stats["unmowed_regions"] if "body is 0.20 m wider than the deck" in r["reason"]]
    assert strip and strip[0]["area_m2"] > 0.2 * 120  # the 0.2 m along the 130 m of edge, less corners
    assert sum(r["area_m2"] for r in stats["unmowed_regions"]) <= stats["missed_area_m2"] + 1e-6
