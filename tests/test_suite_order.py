"""The order in which the suite's workers take its tests (tests/support/schedule.py): the longest work
first, the tests of one shared server together."""

from __future__ import annotations

from pathlib import Path

from tests.support.schedule import SECONDS, SHORT_S, cost, longest_first

REPO = Path(__file__).resolve().parent.parent


def test_units_go_out_longest_first_and_each_units_tests_stay_together_in_order():
    units = {
        "tests/a.py::quick": "tests/a.py::quick",
        "tests/e2e/x.py::one": "browser",
        "tests/system/test_failover.py::t": "tests/system/test_failover.py::t",
        "tests/e2e/x.py::two": "browser",
        "tests/b.py::quick": "tests/b.py::quick",
    }
    known = {"tests/e2e/x.py": 50.0}
    saved = dict(SECONDS)
    SECONDS.clear()
    SECONDS.update({"tests/system/test_failover.py": 120.0, **known})
    try:
        order = longest_first(units, lambda n: n, units.__getitem__)
    finally:
        SECONDS.clear()
        SECONDS.update(saved)
    assert order == [
        "tests/system/test_failover.py::t",
        "tests/e2e/x.py::one",  # 100 s together, in the order they were written
        "tests/e2e/x.py::two",
        "tests/a.py::quick",  # equally short: as collected
        "tests/b.py::quick",
    ]


def test_the_longest_matching_prefix_gives_a_tests_cost():
    assert (
        cost("tests/system/test_faults.py::test_link_cut_halts_after_the_timeout")
        == (SECONDS["tests/system/test_faults.py::test_link_cut"])
    )
    assert cost("tests/system/test_faults.py::test_agent_killed") == SECONDS["tests/system/test_faults.py"]
    assert cost("tests/protocol/test_nothing_listed.py::t") == SHORT_S


def test_every_listed_test_module_exists():
    stale = [p for p in SECONDS if not (REPO / p.split("::", 1)[0]).exists()]
    assert not stale, f"tests/support/schedule.py lists tests that are gone: {stale}"
