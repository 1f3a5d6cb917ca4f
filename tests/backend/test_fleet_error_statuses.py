"""A fleet operation that cannot be done is answered with the status its kind of refusal calls for, and
the domain's own message."""

from __future__ import annotations

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from backend.api.errors import fleet_status, install_error_handlers
from backend.fleet import errors


class _LostOnTheWay(errors.NoAnswer):
    """A kind the API does not list: answered as the kind it is a case of."""


@pytest.mark.parametrize(
    ("error", "status"),
    [
        (errors.NotFound("no mission with id 7"), 404),
        (errors.Conflict("mission 7 is running; only a pending one is dispatched"), 409),
        (errors.Refused("rejected by mower m1: the plan leaves the field"), 409),
        (errors.BadAnswer("mower m1 answered unreadably: not JSON"), 502),
        (errors.LinkDown("the fleet link is not running"), 503),
        (errors.ChangingHands("mower m1 is changing hands between backend replicas; try again"), 503),
        (errors.NoAnswer("mower m1 did not acknowledge pause in time"), 504),
        (_LostOnTheWay("mower m1 did not acknowledge the mission after 3 attempts (6 s)"), 504),
    ],
)
def test_each_kind_of_fleet_error_has_its_status_and_message(error: errors.FleetError, status: int) -> None:
    app = FastAPI()
    install_error_handlers(app)

    @app.post("/act")
    async def act() -> None:
        raise error

    r = TestClient(app).post("/act")
    assert r.status_code == status
    assert r.json() == {"detail": error.message}


@pytest.mark.parametrize(
    "error",
    [
        errors.NotFound("no mission with id 7"),
        errors.Refused("rejected by mower m1: the plan leaves the field"),
        errors.NoAnswer("mower m1 did not acknowledge pause in time"),
        errors.ChangingHands("mower m1 is changing hands between backend replicas"),
        _LostOnTheWay("mower m1 did not acknowledge the mission after 3 attempts (6 s)"),
    ],
)
def test_a_refusal_relayed_from_the_owning_replica_keeps_its_status(error: errors.FleetError) -> None:
    """A replica that does not own the mower answers with the owner's refusal: same status, same words."""
    relayed = errors.from_kind(errors.kind_name(error), error.message)
    assert fleet_status(relayed) == fleet_status(error)
    assert relayed.message == error.message


def test_a_kind_another_replica_names_but_this_one_does_not_know_is_a_bad_answer() -> None:
    assert fleet_status(errors.from_kind("SomethingNew", "x")) == 502
