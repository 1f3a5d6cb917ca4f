"""Every operation of the served OpenAPI, as anonymous, viewer, operator and admin, gets the status its
declared role calls for: 401 without a token, 403 below the role, anything but 401/403 (and never a 500)
from the role up.

ACCESS declares, one line per operation, the least role it needs. An operation the API serves that is
not declared here fails the suite, so a new route cannot ship without someone deciding who may call it;
adding it is one line.
"""

from __future__ import annotations

import re

import pytest

from tests.conftest import login

PUBLIC = "public"
ROLES = ("viewer", "operator", "admin")
RANK = {PUBLIC: -1, "viewer": 0, "operator": 1, "admin": 2}

ACCESS: dict[str, str] = {
    "POST /api/v1/auth/token": PUBLIC,
    "GET /api/v1/auth/me": "viewer",
    "POST /api/v1/auth/logout": "viewer",
    "GET /api/v1/users": "admin",
    "POST /api/v1/users": "admin",
    "DELETE /api/v1/users/{username}": "admin",
    "PATCH /api/v1/users/{username}": "admin",
    "POST /api/v1/users/{username}/revoke-tokens": "admin",
    "GET /api/v1/audit": "admin",
    "GET /api/v1/fields": "viewer",
    "POST /api/v1/fields": "operator",
    "GET /api/v1/fields/{field_id}": "viewer",
    "PUT /api/v1/fields/{field_id}": "operator",
    "DELETE /api/v1/fields/{field_id}": "operator",
    "POST /api/v1/fields/import": "operator",
    "POST /api/v1/fields/import/preview": "operator",
    "GET /api/v1/fields/{field_id}/export": "viewer",
    "POST /api/v1/fields/{field_id}/plans": "operator",
    "GET /api/v1/fields/{field_id}/plans": "viewer",
    "GET /api/v1/plans/{plan_id}": "viewer",
    "GET /api/v1/plans/{plan_id}/mowers": "viewer",
    "POST /api/v1/fields/{field_id}/fleet-plans": "operator",
    "GET /api/v1/fields/{field_id}/fleet-plans": "viewer",
    "GET /api/v1/fleet-plans/{fleet_plan_id}": "viewer",
    "POST /api/v1/fleet-missions": "operator",
    "GET /api/v1/fleet-missions/{fleet_mission_id}": "viewer",
    "GET /api/v1/fleet-missions": "viewer",
    "POST /api/v1/fleet-missions/{fleet_mission_id}/dispatch": "operator",
    "POST /api/v1/fleet-missions/{fleet_mission_id}/pause": "operator",
    "POST /api/v1/fleet-missions/{fleet_mission_id}/resume": "operator",
    "POST /api/v1/fleet-missions/{fleet_mission_id}/abort": "operator",
    "POST /api/v1/fleet-missions/{fleet_mission_id}/reassign": "operator",
    "GET /api/v1/vehicle-profiles": "viewer",
    "POST /api/v1/vehicle-profiles": "admin",
    "GET /api/v1/vehicle-profiles/{profile_id}": "viewer",
    "PUT /api/v1/vehicle-profiles/{profile_id}": "admin",
    "DELETE /api/v1/vehicle-profiles/{profile_id}": "admin",
    "GET /api/v1/mowers": "viewer",
    "POST /api/v1/mowers": "admin",
    "GET /api/v1/mowers/{mower_id}": "viewer",
    "POST /api/v1/mowers/{mower_id}/approve": "admin",
    "POST /api/v1/mowers/{mower_id}/commands": "operator",
    "POST /api/v1/mowers/{mower_id}/record-boundary/stop": "operator",
    "POST /api/v1/missions": "operator",
    "GET /api/v1/missions": "viewer",
    "GET /api/v1/missions/{mission_id}": "viewer",
    "POST /api/v1/missions/{mission_id}/dispatch": "operator",
    "POST /api/v1/missions/{mission_id}/pause": "operator",
    "POST /api/v1/missions/{mission_id}/resume": "operator",
    "POST /api/v1/missions/{mission_id}/abort": "operator",
    "GET /api/v1/missions/{mission_id}/track": "viewer",
    "GET /api/v1/missions/{mission_id}/coverage": "viewer",
    "GET /api/v1/missions/{mission_id}/report": "viewer",
    "GET /api/v1/schedules": "viewer",
    "POST /api/v1/schedules": "operator",
    "GET /api/v1/schedules/{schedule_id}": "viewer",
    "PUT /api/v1/schedules/{schedule_id}": "operator",
    "DELETE /api/v1/schedules/{schedule_id}": "operator",
    "GET /api/v1/alerts": "viewer",
    "POST /api/v1/alerts/{alert_id}/acknowledge": "operator",
    "GET /api/v1/fleet/stats": "admin",
    "GET /api/v1/health": PUBLIC,
    "GET /api/v1/ui-config": PUBLIC,
}


@pytest.fixture
def settings(settings):
    """With the fleet service running, so a refusal can only come from the role check."""
    return settings.model_copy(update={"fleet_link": True})


def served_operations(client) -> list[str]:
    spec = client.get("/openapi.json").json()
    return [f"{method.upper()} {path}" for path, ops in spec["paths"].items() for method in ops]


def expected(operation: str, who: str) -> str:
    need = ACCESS[operation]
    if need == PUBLIC:
        return "allowed"
    if who == "anonymous":
        return "401"
    return "allowed" if RANK[who] >= RANK[need] else "403"


def outcome(status: int) -> str:
    assert status != 500
    return str(status) if status in (401, 403) else "allowed"


def test_every_served_operation_declares_who_may_call_it(client):
    served = served_operations(client)
    undeclared = [op for op in served if op not in ACCESS]
    assert not undeclared, f"declare the least role of these in ACCESS: {undeclared}"
    gone = [op for op in ACCESS if op not in served]
    assert not gone, f"ACCESS declares operations the API no longer serves: {gone}"


def test_the_role_matrix(client, admin_headers, make_user):
    """No body and made-up ids: a role check refuses before anything else is looked at, and what a
    permitted caller gets (404, 422, 409...) does not matter here."""
    passwords = {"viewer": "password-123", "operator": "password-123"}
    for role in passwords:
        make_user(f"matrix-{role}", role)
    wrong: list[str] = []
    for operation in served_operations(client):
        method, path = operation.split(" ", 1)
        url = re.sub(r"\{[^}]*_id\}", "999999", path)
        url = url.replace("{username}", "nobody-by-this-name")
        for who in ("anonymous", *ROLES):
            # a fresh token each time: an operation (logout) may end the one it was called with
            if who == "anonymous":
                headers = {}
            elif who == "admin":
                headers = login(client)
            else:
                headers = login(client, f"matrix-{who}", passwords[who])
            r = client.request(method, url, headers=headers)
            got, want = outcome(r.status_code), expected(operation, who)
            if got != want:
                wrong.append(f"{operation} as {who}: {r.status_code} ({r.text[:80]}), expected {want}")
    assert not wrong, "\n".join(wrong)
