"""The plan format: one writer, one reader, and the mission order that carries a plan unchanged."""

import json

import numpy as np
import pytest
from shapely.geometry import box

from backend.planning import PlanParams, plan_field
from protocol.geo import LocalFrame
from protocol.messages import MAX_MISSION_BYTES, MissionOrder, decode, encode, plan_hash
from protocol.plan_format import PlanFormatError, plan_feature, read_plan, write_plan


def _doc(**props):
    feature = plan_feature(0, "swath", "forward", True, [[0, 0], [0, 10]])
    feature["properties"].update(props)
    return {"type": "FeatureCollection", "features": [feature]}


def test_planner_output_reads_back_with_its_flags_and_stats():
    plan = plan_field(box(0, 0, 30, 20), PlanParams(cut_width_m=1.2, min_turn_radius_m=2.77))
    doc = plan.to_feature_collection()
    read = read_plan(json.loads(json.dumps(doc)))
    assert [f["properties"]["seq"] for f in read["features"]] == list(range(len(plan.segments)))
    assert {f["properties"]["kind"] for f in read["features"]} <= {"swath", "headland", "turn", "transit"}
    assert read["stats"]["swaths"] == plan.stats["swaths"]
    assert read == json.loads(json.dumps(doc))  # the reader returns the document as it is


def test_writer_maps_local_metres_through_the_transform():
    frame = LocalFrame(8.54, 47.37)

    class Seg:
        coords = np.array([[0.0, 0.0], [0.0, 100.0]])
        kind, direction, cutting = "transit", "reverse", False

    doc = write_plan([Seg(), Seg()], transform=frame.coords_to_wgs84, leaving=[1], cleanup_from=1)
    lon, lat = doc["features"][0]["geometry"]["coordinates"][1]
    assert frame.to_local(lon, lat) == pytest.approx((0.0, 100.0), abs=1e-6)
    assert "leaves_field" not in doc["features"][0]["properties"]
    assert doc["features"][1]["properties"] == {
        "seq": 1,
        "kind": "transit",
        "direction": "reverse",
        "cutting": False,
        "leaves_field": True,
        "cleanup": True,
    }


@pytest.mark.parametrize(
    ("props", "message"),
    [
        ({"kind": "spiral"}, "feature 0: properties.kind"),
        ({"direction": "sideways"}, "feature 0: properties.direction"),
        ({"seq": "first"}, "feature 0: properties.seq"),
        ({"leaves_field": True}, "feature 0: only a transit that does not cut may leave the field"),
    ],
)
def test_reader_names_the_feature_and_what_is_wrong(props, message):
    with pytest.raises(PlanFormatError, match=message):
        read_plan(_doc(**props))


def test_reader_refuses_bad_coordinates_and_empty_plans():
    doc = _doc()
    doc["features"][0]["geometry"]["coordinates"] = [[0, 0], [1, float("inf")]]
    with pytest.raises(PlanFormatError, match=r"feature 0: geometry.coordinates.1.1: .*finite"):
        read_plan(doc)
    with pytest.raises(PlanFormatError, match="no features"):
        read_plan({"type": "FeatureCollection", "features": []})
    with pytest.raises(PlanFormatError, match="FeatureCollection"):
        read_plan({"type": "Feature"})


def test_mission_order_carries_a_stored_plan_byte_for_byte():
    # integers stay integers, unknown members stay
    stored = _doc(cleanup=True, custom="kept") | {"stats": {"swaths": 1, "note": "kept"}}
    order = MissionOrder(
        mission_id=1,
        origin=(8.54, 47.37),
        field={"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 0]]]},
        plan=stored,
        cut_width_m=1.2,
        min_turn_radius_m=2.77,
        plan_hash=plan_hash(stored),
    )
    got = decode(MissionOrder, encode(order), MAX_MISSION_BYTES)
    assert got.plan == stored
    assert plan_hash(got.plan) == got.plan_hash
    bad = json.loads(encode(order))
    bad["plan"]["features"][0]["properties"]["kind"] = "spiral"
    with pytest.raises(ValueError, match=r"plan\.features\.0\.properties\.kind"):
        decode(MissionOrder, json.dumps(bad).encode(), MAX_MISSION_BYTES)
