"""Large fields plan their shortlisted swath angles side by side, and many edge passes share their
candidates with a worker; the plan is the same either way."""

import pytest

from backend.planning import PlanParams, parallel, plan_field
from backend.planning.sample_fields import lawn_obstacle
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile

W, R = 1.2, 2.77


def _coords(plan):
    return [(s.kind, s.direction, s.coords.tolist()) for s in plan.segments]


@pytest.mark.timeout(300)
def test_a_plan_made_with_a_worker_process_equals_the_one_made_alone(paper_field, monkeypatch):
    params = PlanParams(W, R, pattern="round_trip")
    monkeypatch.setenv(parallel.WORKERS_ENV, "0")
    alone = plan_field(paper_field, params)
    monkeypatch.setenv(parallel.WORKERS_ENV, "1")
    monkeypatch.setattr(parallel, "PARALLEL_MIN_AREA_M2", 0.0)  # the paper field counts as large
    calls = []
    monkeypatch.setattr(parallel.ProcessPoolExecutor, "submit", _counting(calls))
    shared = plan_field(paper_field, params)
    assert calls, "the second angle was not handed to the worker"
    assert _coords(shared) == _coords(alone)
    assert shared.stats["predicted_missed_fraction"] == alone.stats["predicted_missed_fraction"]


def _counting(calls):
    submit = parallel.ProcessPoolExecutor.submit

    def wrapped(self, fn, *args, **kwargs):
        calls.append(fn)
        return submit(self, fn, *args, **kwargs)

    return wrapped


@pytest.mark.timeout(300)
def test_edge_passes_made_partly_in_the_worker_equal_those_made_alone(monkeypatch):
    # a body wider than its deck: the field's edges get passes, their candidates shared with the worker
    params = plan_params(VehicleProfile())
    field = lawn_obstacle()
    monkeypatch.setenv(parallel.WORKERS_ENV, "0")
    alone = plan_field(field, params)
    assert alone.stats["edge_passes"] > 2
    monkeypatch.setenv(parallel.WORKERS_ENV, "1")
    monkeypatch.setattr(parallel, "SHARE_MIN_ITEMS", 2)  # the lawn's eight edges count as many
    monkeypatch.setattr(parallel, "SHARE_CHUNK", 1)
    calls = []
    monkeypatch.setattr(parallel.ProcessPoolExecutor, "submit", _counting(calls))
    shared = plan_field(field, params)
    assert calls, "no edge pass was handed to the worker"
    assert _coords(shared) == _coords(alone)
    assert shared.stats["predicted_missed_fraction"] == alone.stats["predicted_missed_fraction"]
