"""`mowfleet plan` and the API read a field and a planning request alike: what one refuses, the other
refuses with the same words, and "auto" means the same to both."""

from __future__ import annotations

import json

import pytest

from backend.planning.cli import main as plan_main
from backend.planning.requests import RequestError, auto_or
from protocol.geo import LocalFrame

FRAME = LocalFrame(8.54, 47.37)


def ring(points: list[tuple[float, float]]) -> list[list[float]]:
    return [list(p) for p in FRAME.coords_to_wgs84(points)]


BOWTIE = {"type": "Polygon", "coordinates": [ring([(0, 0), (60, 60), (60, 0), (0, 60), (0, 0)])]}
BIG = {"type": "Polygon", "coordinates": [ring([(0, 0), (400, 0), (400, 400), (0, 400), (0, 0)])]}
SMALL = {"type": "Polygon", "coordinates": [ring([(0, 0), (30, 0), (30, 33), (0, 33), (0, 0)])]}


def cli_error(tmp_path, capsys, geometry: dict, *args: str) -> str:
    src = tmp_path / "field.geojson"
    src.write_text(json.dumps({"type": "Feature", "properties": {}, "geometry": geometry}))
    assert plan_main([str(src), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err.removeprefix("mowfleet plan: ").rstrip("\n")


def api_plan_error(client, headers, geometry: dict, request: dict) -> str:
    field = client.post("/api/v1/fields", json={"name": "f", "geometry": geometry}, headers=headers)
    assert field.status_code == 201, field.text
    r = client.post(f"/api/v1/fields/{field.json()['id']}/plans", json=request, headers=headers)
    assert r.status_code == 422, r.text
    return r.json()["detail"]


def test_a_field_that_crosses_itself_is_refused_by_both_with_the_same_reason(
    client, admin_headers, tmp_path, capsys
):
    r = client.post("/api/v1/fields", json={"name": "bowtie", "geometry": BOWTIE}, headers=admin_headers)
    assert r.status_code == 422
    reason = r.json()["detail"].removeprefix("geometry: ")
    assert "crosses itself at (lon 8.54" in reason
    said = cli_error(tmp_path, capsys, BOWTIE, "--cut-width", "1.2", "--min-turn-radius", "2.77")
    assert reason in said


@pytest.mark.parametrize(
    "geometry, request_, words",
    [
        (BIG, {"cut_width_m": 0.05, "min_turn_radius_m": 2.77}, "km of swaths"),  # an absurd cut width
        (SMALL, {"cut_width_m": 0.5, "min_turn_radius_m": 100}, "needs 200 m to turn"),
    ],
)
def test_a_request_no_plan_can_answer_is_refused_by_both_in_the_same_words(
    client, admin_headers, tmp_path, capsys, geometry, request_, words
):
    detail = api_plan_error(client, admin_headers, geometry, request_)
    assert detail.startswith("cannot plan this field: ") and words in detail
    args = [
        "--cut-width",
        str(request_["cut_width_m"]),
        "--min-turn-radius",
        str(request_["min_turn_radius_m"]),
    ]
    assert cli_error(tmp_path, capsys, geometry, *args) == detail


def test_auto_leaves_the_choice_to_the_planner_and_anything_else_must_be_a_finite_number():
    assert auto_or("auto", float, "angle") is None and auto_or(None, int, "passes") is None
    assert auto_or("12.5", float, "angle") == 12.5 and auto_or(3, int, "passes") == 3
    with pytest.raises(RequestError, match="angle must be a number or auto, got 'north'"):
        auto_or("north", float, "angle")
    with pytest.raises(RequestError, match="angle must be finite"):
        auto_or("inf", float, "angle")
    with pytest.raises(RequestError, match="passes must be a number or auto"):
        auto_or("2.5", int, "passes")


def test_the_cli_plans_a_wgs84_field_in_the_frame_the_api_stores_it_in(
    client, admin_headers, tmp_path, capsys
):
    src = tmp_path / "field.geojson"
    src.write_text(json.dumps(SMALL))
    out = tmp_path / "plan.geojson"
    assert (
        plan_main(
            [str(src), "--cut-width", "1.2", "--min-turn-radius", "2.77", "--angle", "0", "--out", str(out)]
        )
        == 0
    )
    cli_stats = json.loads(capsys.readouterr().out)
    field = client.post("/api/v1/fields", json={"name": "f", "geometry": SMALL}, headers=admin_headers).json()
    r = client.post(
        f"/api/v1/fields/{field['id']}/plans",
        json={"cut_width_m": 1.2, "min_turn_radius_m": 2.77, "angle_deg": 0},
        headers=admin_headers,
    )
    assert r.status_code == 201, r.text
    api_stats = r.json()["stats"]
    for key in ("swaths", "field_area_m2", "predicted_missed_fraction"):
        assert cli_stats[key] == pytest.approx(api_stats[key], rel=1e-6), key
