"""A fleet operation that cannot be done is answered with the status its kind of refusal calls for, and
the domain's own message."""

from __future__ import annotations

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from backend.api.errors import install_error_handlers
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
