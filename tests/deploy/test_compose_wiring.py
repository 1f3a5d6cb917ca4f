"""docker-compose.yml cannot run here (no Docker engine), so its wiring is checked against the code."""

import json
import re
from pathlib import Path

import yaml

from backend.config import Settings

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
SERVICES = COMPOSE["services"]


def _json5_to_json(text: str) -> dict:
    """Enough of JSON5 for our config: comments, unquoted keys, trailing commas."""
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r"([{,]\s*)([A-Za-z_][A-Za-z0-9_]*)\s*:", r'\1"\2":', text)
    text = re.sub(r",(\s*[}\]])", r"\1", text)
    return json.loads(text)


ROUTER = _json5_to_json((ROOT / "deploy/zenoh/router.json5").read_text())


def test_the_deployment_has_its_four_parts():
    assert {"db", "zenoh", "backend"} <= SERVICES.keys()
    assert any(s.get("command", [None])[0] == "mower-agent" for s in SERVICES.values())


def test_backend_environment_names_are_real_settings():
    known = {f"MOWFLEET_{name.upper()}" for name in Settings.model_fields}
    env = SERVICES["backend"]["environment"]
    assert set(env) <= known, set(env) - known
    assert env["MOWFLEET_DATABASE_URL"].startswith("postgresql+psycopg://")
    assert "@db:5432/" in env["MOWFLEET_DATABASE_URL"]
    assert env["MOWFLEET_ZENOH_MODE"] == "client"
    # the backend connects to the router service on the port the router listens on
    host_port = env["MOWFLEET_ZENOH_CONNECT"].removeprefix("tcp/")
    host, port = host_port.split(":")
    assert host == "zenoh"
    assert any(e.endswith(f":{port}") for e in ROUTER["listen"]["endpoints"])


def test_database_credentials_match():
    db_env = SERVICES["db"]["environment"]
    url = SERVICES["backend"]["environment"]["MOWFLEET_DATABASE_URL"]
    user, rest = url.removeprefix("postgresql+psycopg://").split(":", 1)
    assert user == db_env["POSTGRES_USER"]
    assert url.endswith("/" + db_env["POSTGRES_DB"])
    assert rest.split("@")[0] == db_env["POSTGRES_PASSWORD"]


def test_backend_port_is_published_and_served():
    backend = SERVICES["backend"]
    assert "8000:8000" in backend["ports"]
    cmd = backend["command"]
    assert cmd[:2] == ["mowfleet", "serve"] and cmd[cmd.index("--port") + 1] == "8000"
    assert cmd[cmd.index("--host") + 1] == "0.0.0.0"


def test_router_authenticates_every_user_and_denies_by_default():
    creds = dict(
        line.split(":", 1) for line in (ROOT / "deploy/zenoh/credentials.txt").read_text().split() if line
    )
    acl = ROUTER["access_control"]
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert ROUTER["scouting"]["multicast"]["enabled"] is False
    usernames = {u for s in acl["subjects"] for u in s["usernames"]}
    assert usernames <= creds.keys()
    assert SERVICES["backend"]["environment"]["MOWFLEET_ZENOH_USER"] in usernames
    backend_pw = SERVICES["backend"]["environment"]["MOWFLEET_ZENOH_PASSWORD"]
    assert backend_pw.endswith(creds["backend"] + "}")


def test_each_simulated_mower_may_only_use_its_own_prefix():
    acl = ROUTER["access_control"]
    rules = {r["id"]: r for r in acl["rules"]}
    policies = {p["id"]: p for p in acl["policies"]}
    for name, svc in SERVICES.items():
        cmd = svc.get("command") or []
        if not cmd or cmd[0] != "mower-agent":
            continue
        mower_id = cmd[cmd.index("--id") + 1]
        assert svc["environment"]["MOWER_ZENOH_USER"] == mower_id, name
        assert cmd[cmd.index("--zenoh") + 1] == "tcp/zenoh:7447"
        policy = policies[mower_id]
        publish_rules = [
            rules[r]
            for r in policy["rules"]
            if "put" in rules[r]["messages"] and "ingress" in rules[r]["flows"]
        ]
        assert publish_rules, f"{mower_id} cannot publish at all"
        for rule in publish_rules:
            assert rule["key_exprs"] == [f"mowfleet/v1/mower/{mower_id}/**"]
        # a mower never sends queries (missions and commands come only from the backend)
        assert not any(
            "query" in rules[r]["messages"] and "ingress" in rules[r]["flows"] for r in policy["rules"]
        )
