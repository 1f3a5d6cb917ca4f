"""A stopped mower's unfinished part of a fleet mission handed to another: the backend and two agents as
separate processes over Zenoh TCP. Mower A is paused half way through its region, its remainder goes to
the idle mower B, which starts where A stopped and finishes it; together they mow what the plan
predicted."""

from __future__ import annotations

import pytest

from tests.system.harness import wait_for
from tests.system.test_fleet_missions import rectangle
from tests.system.test_fleet_plan_two_mowers import ON_SQLITE, start_mowers


def segments(live, mower_id: str, mission_id: int) -> list[int]:
    """The plan segment of each telemetry sample the mower sent on the mission, in order."""
    return [
        int(msg["telemetry"]["segment"])
        for msg in live.of_type("telemetry")
        if msg["mower_id"] == mower_id
        and msg["telemetry"].get("mission_id") == mission_id
        and msg["telemetry"].get("segment") is not None
    ]


@pytest.mark.timeout(900)  # whole missions of two mowers one after another: minutes on a loaded machine
@ON_SQLITE
def test_a_paused_mowers_remainder_is_handed_over_and_finished_by_another(system):
    start_mowers(system, {"a": (30.0, 8.0), "b": (30.0, 48.0)})
    live = system.live()
    try:
        field = system.ok("POST", "/fields", json={"name": "one", "geometry": rectangle(24, 16)})
        system.wait_online("a")
        system.wait_online("b")
        fp = system.ok("POST", f"/fields/{field['id']}/fleet-plans", json={"mower_ids": ["a"]})
        fm = system.ok("POST", "/fleet-missions", json={"fleet_plan_id": fp["id"]})
        url = f"/fleet-missions/{fm['id']}"
        (first,) = fm["missions"]
        system.wait_state(first["id"], "running", 60)
        reassign = {"from_mower_id": "a", "to_mower_id": "b"}
        # a running mission is not handed over
        r = system.api("POST", f"{url}/reassign", json=reassign)
        assert r.status_code == 409 and "is running" in r.json()["detail"], r.text

        wait_for(lambda: system.mission(first["id"])["progress"] > 0.5, 300, "half way")
        system.ok("POST", f"{url}/pause", params={"mower_id": "a"})
        system.wait_state(first["id"], "paused", 60)
        wait_for(
            lambda: abs(system.ok("GET", "/mowers/a")["telemetry"]["speed_mps"]) < 0.01, 60, "standstill"
        )
        stopped_at = segments(live, "a", first["id"])[-1]
        assert stopped_at > 0
        r = system.api("POST", f"{url}/reassign", json={"from_mower_id": "a", "to_mower_id": "nobody"})
        assert r.status_code == 404 and "nobody" in r.text, r.text

        got = system.ok("POST", f"{url}/reassign", json=reassign)
        assert got["errors"] == [], got
        a_part, b_part = got["missions"]
        assert a_part["mower_id"] == "a" and b_part["mower_id"] == "b"
        assert a_part["state"] == "aborted" and "handed over to mower b" in a_part["reason"]
        assert a_part["handed_over_to_mission_id"] == b_part["id"]
        assert b_part["takes_over_mission_id"] == a_part["id"]
        assert b_part["plan_id"] == a_part["plan_id"] and b_part["position"] == a_part["position"]
        assert b_part["state"] in ("dispatched", "running")
        # handed over once only
        r = system.api("POST", f"{url}/reassign", json=reassign)
        assert r.status_code == 409 and "already" in r.text, r.text

        system.wait_state(b_part["id"], "completed", 600)
        done = wait_for(lambda: (f := system.ok("GET", url))["finished"] and f, 60, "finished")
        # B started where A stopped, not at the plan's beginning
        start = segments(live, "b", b_part["id"])[0]
        assert stopped_at - 1 <= start <= stopped_at, (start, stopped_at)
        # together they mowed what the plan predicted, and neither alone did
        each = [m["covered_fraction"] for m in done["missions"]]
        assert done["covered_fraction"] >= done["predicted_covered_fraction"] - 0.02, done
        # A is paused past half way, but on a loaded machine it may drive on a while before the pause
        # lands: each mowed a real share, and the union is more than either (not a fixed split)
        assert min(each) > 0.1 and max(each) < done["covered_fraction"] - 0.1, each
        assert done["makespan_s"] > 0
    finally:
        live.close()
