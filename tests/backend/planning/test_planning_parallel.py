"""Large fields plan their shortlisted swath angles side by side, and many edge passes share their
candidates with a worker; the plan is the same either way."""

import dataclasses

import numpy as np
import pytest

from backend.planning import PlanParams, footprint, parallel, plan_field
from backend.planning.sample_fields import lawn_obstacle
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile

W, R = 1.2, 2.77


def _coords(plan):
    return [(s.kind, s.direction, s.coords.tolist()) for s in plan.segments]


@pytest.mark.timeout(300)
def test_a_plan_made_with_a_worker_process_equals_the_one_made_alone(paper_field, monkeypatch):
    params = PlanParams(W, R, pattern="round_trip")
    # the paper field counts as large
    _planned_alone_and_with_the_worker(
        paper_field, params, monkeypatch, {"PARALLEL_MIN_AREA_M2": 0.0}, "the second angle"
    )


def _planned_alone_and_with_the_worker(field, params, monkeypatch, shared_settings, what):
    """The field planned in one process, then with a worker (``parallel``'s settings as given, so that it
    is handed work); asserts the worker was given work and the two plans are the same. The first plan."""
    monkeypatch.setenv(parallel.WORKERS_ENV, "0")
    alone = plan_field(field, params)
    monkeypatch.setenv(parallel.WORKERS_ENV, "1")
    for name, value in shared_settings.items():
        monkeypatch.setattr(parallel, name, value)
    calls = []
    monkeypatch.setattr(parallel.ProcessPoolExecutor, "submit", _counting(calls))
    shared = plan_field(field, params)
    assert calls, f"{what} was not handed to the worker"
    assert _coords(shared) == _coords(alone)
    assert shared.stats["predicted_missed_fraction"] == alone.stats["predicted_missed_fraction"]
    return alone


def _counting(calls):
    submit = parallel.ProcessPoolExecutor.submit

    def wrapped(self, fn, *args, **kwargs):
        calls.append(fn)
        return submit(self, fn, *args, **kwargs)

    return wrapped


@pytest.mark.timeout(300)
def test_edge_passes_made_partly_in_the_worker_equal_those_made_alone(monkeypatch):
    # a body wider than its deck: the field's edges get passes, their candidates shared with the worker
    # the lawn's eight edges count as many
    alone = _planned_alone_and_with_the_worker(
        lawn_obstacle(),
        plan_params(VehicleProfile()),
        monkeypatch,
        {"SHARE_MIN_ITEMS": 2, "SHARE_CHUNK": 1},
        "an edge pass",
    )
    assert alone.stats["edge_passes"] > 2


@pytest.mark.timeout(300)
def test_a_route_swept_in_pieces_with_the_worker_gives_the_figures_of_one_sweep(monkeypatch):
    params = plan_params(VehicleProfile())
    field = lawn_obstacle()
    monkeypatch.setenv(parallel.WORKERS_ENV, "0")
    plan = plan_field(field, params)
    # three segments moved so that the body leaves the field along them, one by far the most
    route = list(plan.segments)
    for k, dx in ((len(route) // 4, 2.0), (len(route) // 2, 9.0), (3 * len(route) // 4, 4.0)):
        route[k] = dataclasses.replace(route[k], coords=route[k].coords + np.array([dx, 0.0]))
    exempt = set(plan.exempt)
    whole = footprint.sweep(route, field, params, exempt)
    assert whole.violations >= 2 and whole.worst is not None
    monkeypatch.setenv(parallel.WORKERS_ENV, "1")
    monkeypatch.setattr(footprint, "SHARED_SWEEP_SEGMENTS", 10)
    calls = []
    monkeypatch.setattr(parallel.ProcessPoolExecutor, "submit", _counting(calls))
    pieces = footprint.shared_sweep(route, field, params, exempt)
    assert calls, "no piece was handed to the worker"
    assert pieces == whole
    assert footprint.shared_sweep(plan.segments, field, params, exempt) == footprint.sweep(
        plan.segments, field, params, exempt
    )
