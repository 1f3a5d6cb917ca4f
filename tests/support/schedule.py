"""The order in which pytest-xdist's workers take the suite's tests: the longest work first.

`--dist loadgroup` hands out work units (a test, or every test of one xdist group) in the order they are
collected (`--no-loadscope-reorder`). A unit handed out last that runs for minutes keeps its worker busy
after the others have finished, so the units go out by their known cost, longest first (the greedy rule
that keeps the last worker's tail short). The costs are what `--durations` printed for a whole run on a
two-core machine; a test not listed is counted as short. A wrong or stale figure only changes the order.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TypeVar

T = TypeVar("T")

# Seconds one test takes (setup, call and teardown; a module fixture's start counted on each of its tests),
# by the start of its node id: the longest prefix that matches wins, so a module's figure may be refined test
# by test. Rounded from `--durations` on a two-core machine (a loaded run's figures scaled down to an
# unloaded one's); only their order matters.
SECONDS: dict[str, float] = {
    # whole missions of processes over Zenoh
    "tests/system/test_failover.py": 55,
    "tests/system/test_failover.py::test_failover_router_killed": 50,
    "tests/system/test_fleet_plan_two_mowers.py": 160,
    "tests/system/test_fleet_reassign.py": 100,
    "tests/system/test_fleet_missions.py::test_plan_dispatch_watch_pause_resume_complete": 70,
    "tests/system/test_fleet_missions.py::test_boundary_recorded_by_driving_becomes_a_field": 30,
    "tests/system/test_fleet_missions.py": 10,
    "tests/system/test_hardware_path.py": 80,
    "tests/system/test_load.py": 60,
    "tests/system/test_multipart_field.py": 45,
    "tests/system/test_faults.py::test_link_cut": 35,
    "tests/system/test_faults.py": 22,
    "tests/system/test_db_stall.py": 20,
    "tests/system/test_way_back.py::test_a_paused_mower_drives_back_round_the_pond_to_its_mission_start": 45,
    "tests/system/test_video.py::test_video_on_a_congested_link": 60,
    "tests/system/test_video.py": 16,
    "tests/system/": 10,
    # browser tests: a module's own server and mower, or the session's server
    "tests/e2e/test_ui_real_schedule.py": 52,
    "tests/e2e/test_ui_real_mission.py": 40,
    "tests/e2e/test_ui_real_fleet_mission.py::test_two_mowers_share_a_field_from_the_ui": 60,
    "tests/e2e/test_ui_real_fleet_mission.py": 20,
    "tests/e2e/test_ui_real_alerts.py": 20,
    "tests/e2e/test_ui_return_home.py": 45,
    "tests/e2e/test_ui_phone.py": 15,
    "tests/e2e/test_ui_remote_control.py": 15,
    "tests/e2e/test_ui_video.py": 18,
    "tests/e2e/test_ui_map_view.py": 20,
    "tests/e2e/": 5,
    # the agent's missions in one process, on the simulated or the wall clock
    "tests/onboard_agent/test_agent.py::test_a_two_part_field": 9,
    "tests/onboard_agent/test_agent.py::test_a_plan_checked_for_the_mowers_body": 20,
    "tests/onboard_agent/test_agent.py": 3,
    "tests/onboard_agent/test_hardware_path.py": 40,
    # the planner on real fields
    "tests/backend/planning/test_planning_plans.py::test_multipolygon_plans_every_part": 8,
    "tests/backend/planning/test_planning_plans.py::test_random_fields_keep_constraints_and_coverage": 13,
    "tests/backend/planning/test_planning_plans.py::test_l_field_and_pond_field": 18,
    "tests/backend/planning/test_planning_plans.py": 4,
    "tests/backend/planning/test_footprint.py::test_random_fields_keep_the_whole_body_inside": 26,
    "tests/backend/planning/test_fleet_split.py": 8,
    "tests/backend/planning/test_planning_parallel.py": 9,
}

SHORT_S = 0.2  # a test not listed above


def cost(nodeid: str) -> float:
    """The known seconds of a test (its node id without the xdist group suffix)."""
    best = ""
    for prefix in SECONDS:
        if nodeid.startswith(prefix) and len(prefix) > len(best):
            best = prefix
    return SECONDS[best] if best else SHORT_S


def longest_first(items: Iterable[T], nodeid: Callable[[T], str], unit: Callable[[T], str]) -> list[T]:
    """The items with each work unit's together, the units by their summed cost, longest first; within a
    unit, and between units of equal cost, the collected order stays."""
    items = list(items)
    totals: dict[str, float] = {}
    first: dict[str, int] = {}
    for i, item in enumerate(items):
        u = unit(item)
        totals[u] = totals.get(u, 0.0) + cost(nodeid(item))
        first.setdefault(u, i)
    order = {u: (-totals[u], first[u]) for u in totals}
    return [item for _, item in sorted(enumerate(items), key=lambda p: (*order[unit(p[1])], p[0]))]
