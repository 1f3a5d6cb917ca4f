"""A database that stops answering (connections open, nothing comes back) while requests wait on it:
telemetry ingest and the live map go on, because no endpoint waits for the database on the event loop."""

from __future__ import annotations

import json
import threading

import httpx
import pytest

from tests.system.harness import System, wait_for
from tests.system.test_faults import EVERY_SAMPLE, PLAN, assert_every_published_sample_stored, start_mission
from tests.system.test_fleet_missions import rectangle


@pytest.mark.timeout(900)
def test_a_stalled_database_stalls_neither_ingest_nor_the_live_map(tmp_path, proxied_pg):
    proxy = proxied_pg.proxy
    # the URL's own connect_timeout wins: a new connection waits for the stalled database as long as a
    # query on an open one does, so every request below is still waiting when the test looks
    system = System(tmp_path, database_url=proxied_pg.url + "?connect_timeout=300")
    live = None
    try:
        system.start_backend(EVERY_SAMPLE)
        system.register("m1")
        system.start_agent("m1")
        m = start_mission(system)
        field_id = system.ok("GET", "/fields")[0]["id"]
        live = system.live()
        geojson = json.dumps({"type": "Feature", "geometry": rectangle(20, 10), "properties": {}})
        # every endpoint that is async and uses the database, each waiting on it at once
        calls = [
            ("POST", f"/fields/{field_id}/plans", {"json": PLAN | {"mower_id": "m1"}}),
            ("POST", "/fields/import", {"files": {"file": ("f.geojson", geojson)}, "data": {"name": "x"}}),
            ("POST", f"/missions/{m['id']}/pause", {}),
            ("GET", f"/missions/{m['id']}/track", {}),
            ("GET", f"/missions/{m['id']}/coverage", {}),
            ("POST", "/mowers/m1/commands", {"json": {"command": "deck_height", "deck_height_cm": 10}}),
            ("POST", "/mowers/m1/record-boundary/stop", {"json": {"name": "b"}}),
        ]
        answers: dict[str, int | str] = {}

        def call(method: str, path: str, kw: dict) -> None:
            try:
                r = httpx.request(
                    method, f"{system.base}/api/v1{path}", headers=system.headers, timeout=600, **kw
                )
                answers[path] = r.status_code
            except httpx.HTTPError as exc:
                answers[path] = repr(exc)

        system.ok("GET", "/auth/me")  # the token is checked now, so the requests below get to their endpoints
        proxy.stall()
        threads = [threading.Thread(target=call, args=c, daemon=True) for c in calls]
        for t in threads:
            t.start()

        def seqs() -> set[int]:
            return {x["telemetry"]["seq"] for x in live.of_type("telemetry") if x["mower_id"] == "m1"}

        before = max(seqs(), default=-1)
        wait_for(
            lambda: len({s for s in seqs() if s > before}) >= 50,
            120,
            "live telemetry while the database is stalled",
        )
        assert not answers, f"answered while the database was stalled: {answers}"
        proxy.resume()
        for t in threads:
            t.join(300)
        assert len(answers) == len(calls) and all(isinstance(v, int) for v in answers.values()), answers
        assert all(v < 500 for v in answers.values()), answers
        # and nothing the mower published meanwhile was lost on the way to the database
        assert_every_published_sample_stored(system, m["id"], lambda: proxied_pg.stored_track(m["id"]))
    finally:
        if live is not None:
            live.close()
        system.stop()
