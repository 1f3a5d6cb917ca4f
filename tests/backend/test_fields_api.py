import pytest

from protocol.geo import LocalFrame

FRAME = LocalFrame(11.0, 48.0)


def square(x0=0.0, y0=0.0, size=100.0):
    return [
        list(p)
        for p in FRAME.coords_to_wgs84(
            [(x0, y0), (x0 + size, y0), (x0 + size, y0 + size), (x0, y0 + size), (x0, y0)]
        )
    ]


def polygon(*rings):
    return {"type": "Polygon", "coordinates": list(rings)}


def test_create_read_update_delete(client, admin_headers, make_user):
    op = make_user("otto", "operator")
    r = client.post("/api/v1/fields", json={"name": "north lawn", "geometry": polygon(square())}, headers=op)
    assert r.status_code == 201, r.text
    f = r.json()
    assert f["area_m2"] == pytest.approx(10_000, rel=1e-3)
    assert {"id", "created_at", "updated_at", "origin"} <= f.keys()
    assert client.get(f"/api/v1/fields/{f['id']}", headers=op).json()["name"] == "north lawn"

    with_hole = polygon(square(), square(40, 40, 10))
    r = client.put(
        f"/api/v1/fields/{f['id']}", json={"name": "north lawn, pond", "geometry": with_hole}, headers=op
    )
    assert r.status_code == 200
    assert r.json()["area_m2"] == pytest.approx(9_900, rel=1e-3)
    assert r.json()["updated_at"] >= f["updated_at"]
    assert [x["id"] for x in client.get("/api/v1/fields", headers=op).json()] == [f["id"]]

    assert client.delete(f"/api/v1/fields/{f['id']}", headers=op).status_code == 204
    assert client.get(f"/api/v1/fields/{f['id']}", headers=op).status_code == 404


def test_multipolygon_field(client, admin_headers):
    geom = {"type": "MultiPolygon", "coordinates": [[square()], [square(200, 0, 50)]]}
    r = client.post("/api/v1/fields", json={"name": "two parts", "geometry": geom}, headers=admin_headers)
    assert r.status_code == 201
    assert r.json()["area_m2"] == pytest.approx(12_500, rel=1e-3)


def test_viewer_reads_but_cannot_change(client, admin_headers, make_user):
    viewer = make_user("vera", "viewer")
    f = client.post(
        "/api/v1/fields", json={"name": "a", "geometry": polygon(square())}, headers=admin_headers
    ).json()
    assert client.get("/api/v1/fields", headers=viewer).status_code == 200
    assert (
        client.post(
            "/api/v1/fields", json={"name": "b", "geometry": polygon(square())}, headers=viewer
        ).status_code
        == 403
    )
    assert (
        client.put(
            f"/api/v1/fields/{f['id']}", json={"name": "b", "geometry": polygon(square())}, headers=viewer
        ).status_code
        == 403
    )
    assert client.delete(f"/api/v1/fields/{f['id']}", headers=viewer).status_code == 403


def _bowtie():
    return [list(p) for p in FRAME.coords_to_wgs84([(0, 0), (100, 100), (100, 0), (0, 100), (0, 0)])]


MALFORMED = [
    ("not a polygon", {"type": "Point", "coordinates": [11.0, 48.0]}, "Polygon or MultiPolygon"),
    ("a feature", {"type": "Feature", "geometry": polygon(square())}, "not a Feature"),
    ("no coordinates", {"type": "Polygon"}, "non-empty list of rings"),
    ("ring not a list", {"type": "Polygon", "coordinates": ["abc"]}, "list of positions"),
    ("two distinct points", polygon([[11, 48], [11.001, 48], [11, 48], [11, 48]]), "at least 3 distinct"),
    ("unclosed ring", polygon(square()[:-1]), "not closed"),
    ("self-intersection", polygon(_bowtie()), "crosses itself at (lon"),
    ("hole outside", polygon(square(), square(300, 300, 10)), "outside the field boundary"),
    ("hole touching shell", polygon(square(), square(0, 40, 10)), "touches the field boundary"),
    ("overlapping holes", polygon(square(), square(20, 20, 20), square(30, 30, 20)), "overlap"),
    (
        "longitude out of range",
        polygon([[181, 0], [181.001, 0], [181.001, 0.001], [181, 0]]),
        "longitude 181",
    ),
    ("latitude out of range", polygon([[0, 91], [0.001, 91], [0.001, 91.001], [0, 91]]), "latitude 91"),
    ("nan", polygon([[11, 48], ["NaN", 48], [11.001, 48.001], [11, 48]]), "numbers"),
    ("string coordinate", polygon([[11, 48], ["11.001", 48], [11.001, 48.001], [11, 48]]), "numbers"),
    (
        "position with one number",
        polygon([[11], [11.001, 48], [11.001, 48.001], [11]]),
        "[longitude, latitude]",
    ),
    ("tiny", polygon(square(size=0.5)), "at least 1 m2"),
    ("huge", polygon(square(size=20_000)), "at most 100 km2"),
    (
        "overlapping parts",
        {"type": "MultiPolygon", "coordinates": [[square()], [square(50, 50, 100)]]},
        "overlap",
    ),
]


@pytest.mark.parametrize(("case", "geometry", "message"), MALFORMED, ids=[c[0] for c in MALFORMED])
def test_malformed_fields_get_a_clear_4xx_and_store_nothing(client, admin_headers, case, geometry, message):
    r = client.post("/api/v1/fields", json={"name": case, "geometry": geometry}, headers=admin_headers)
    assert 400 <= r.status_code < 500, r.text
    assert message in r.json()["detail"]
    assert client.get("/api/v1/fields", headers=admin_headers).json() == []


def test_real_nan_and_infinity_in_json_are_refused(client, admin_headers):
    body = (
        '{"name": "n", "geometry": {"type": "Polygon", "coordinates": '
        "[[[11, 48], [NaN, 48], [11.001, 48.001], [11, 48]]]}}"
    )
    r = client.post(
        "/api/v1/fields", content=body, headers={**admin_headers, "content-type": "application/json"}
    )
    assert r.status_code == 422
    assert "NaN or infinity" in r.json()["detail"] or "JSON" in r.json()["detail"]
    body = body.replace("NaN", "Infinity")
    r = client.post(
        "/api/v1/fields", content=body, headers={**admin_headers, "content-type": "application/json"}
    )
    assert r.status_code == 422


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('{"name": "x", "geometry": {', "not valid JSON"),
        ('{"geometry": {"type": "Polygon", "coordinates": []}}', "name"),
        ('{"name": "   ", "geometry": {"type": "Polygon"}}', "blank"),
        ("[1, 2, 3]", "body"),
        ('{"name": "x", "geometry": 5}', "geometry"),
    ],
)
def test_broken_request_bodies_are_named(client, admin_headers, body, message):
    r = client.post(
        "/api/v1/fields", content=body, headers={**admin_headers, "content-type": "application/json"}
    )
    assert r.status_code == 422
    assert message in r.json()["detail"]


def test_a_body_over_5_mb_is_refused_before_it_is_read(client, admin_headers):
    big = (
        '{"name": "x", "geometry": {"type": "Polygon", "coordinates": [[' + "[11.0, 48.0]," * 500_000 + "]]}}"
    )
    r = client.post(
        "/api/v1/fields", content=big, headers={**admin_headers, "content-type": "application/json"}
    )
    assert r.status_code == 413
    assert "5 MB" in r.json()["detail"]

    def chunks():  # no Content-Length: the limit is applied while streaming
        for _ in range(80):
            yield b" " * 100_000

    r = client.post(
        "/api/v1/fields", content=chunks(), headers={**admin_headers, "content-type": "application/json"}
    )
    assert r.status_code == 413


def test_a_failed_update_leaves_the_field_unchanged(client, admin_headers):
    f = client.post(
        "/api/v1/fields", json={"name": "keep", "geometry": polygon(square())}, headers=admin_headers
    )
    fid = f.json()["id"]
    r = client.put(
        f"/api/v1/fields/{fid}",
        json={"name": "broken", "geometry": polygon(_bowtie())},
        headers=admin_headers,
    )
    assert r.status_code == 422
    assert client.get(f"/api/v1/fields/{fid}", headers=admin_headers).json() == f.json()


def test_unknown_field_is_404(client, admin_headers):
    r = client.get("/api/v1/fields/999", headers=admin_headers)
    assert r.status_code == 404 and "999" in r.json()["detail"]


def test_database_unavailable_answers_503_with_a_clear_message(client, admin_headers, app):
    from backend.db.session import make_engine, make_session_factory

    good = app.state.session_factory, app.state.read_session_factory
    dead = make_engine("postgresql+psycopg://nobody@127.0.0.1:1/nothing?connect_timeout=2")
    app.state.session_factory = app.state.read_session_factory = make_session_factory(dead)
    try:
        r = client.get("/api/v1/fields", headers=admin_headers)
        assert r.status_code == 503
        assert "database unavailable" in r.json()["detail"]
        assert r.headers.get("retry-after") == "5"
    finally:
        app.state.session_factory, app.state.read_session_factory = good
        dead.dispose()
    assert client.get("/api/v1/fields", headers=admin_headers).status_code == 200


def test_a_plan_whose_turns_cannot_fit_in_the_field_is_refused_at_once(client, admin_headers):
    ring = [[8.54, 47.37], [8.5404, 47.37], [8.5404, 47.3703], [8.54, 47.3703], [8.54, 47.37]]  # 30 x 33 m
    field = client.post(
        "/api/v1/fields",
        json={"name": "small", "geometry": {"type": "Polygon", "coordinates": [ring]}},
        headers=admin_headers,
    ).json()
    r = client.post(
        f"/api/v1/fields/{field['id']}/plans",
        json={"cut_width_m": 0.5, "min_turn_radius_m": 100},
        headers=admin_headers,
    )
    assert r.status_code == 422
    assert "needs 200 m to turn" in r.json()["detail"] and "33." in r.json()["detail"]
