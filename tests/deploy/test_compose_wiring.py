"""docker-compose.yml cannot run here (no Docker engine), so its wiring is checked against the code,
and against the secrets deploy/first-run.sh makes."""

import json
import re
import subprocess
from pathlib import Path

import pytest
import yaml

from backend.config import Settings
from backend.secret_policy import problems
from tests.deploy.zenoh_router import MOUNTED_SECRETS, credentials, env_file, first_run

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
    assert env["MOWFLEET_ZENOH_CONNECT"].startswith("tls/")  # the fleet link is encrypted
    host_port = env["MOWFLEET_ZENOH_CONNECT"].removeprefix("tls/")
    host, port = host_port.split(":")
    assert host == "zenoh"
    assert [e for e in ROUTER["listen"]["endpoints"] if e.endswith(f":{port}")] == [f"tls/0.0.0.0:{port}"]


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


VAR = re.compile(r"\$\{(\w+)(:[?-])([^}]*)\}")


def interpolate(value: str, env: dict[str, str]) -> str:
    """Compose's ${VAR:?message} and ${VAR:-default}."""

    def one(m: re.Match) -> str:
        name, op, arg = m.groups()
        if env.get(name):
            return env[name]
        if op == ":?":
            raise KeyError(f"{name}: {arg}")
        return arg

    return VAR.sub(one, value)


@pytest.fixture(scope="module")
def checkout(tmp_path_factory) -> Path:
    """A deployment's checkout after deploy/first-run.sh."""
    root = tmp_path_factory.mktemp("checkout")
    first_run(root)
    return root


def environment(service: str, env: dict[str, str]) -> dict[str, str]:
    return {k: interpolate(str(v), env) for k, v in SERVICES[service]["environment"].items()}


def test_nothing_secret_has_a_default():
    """Without the generated .env compose refuses to start; no password or key is in the file."""
    text = (ROOT / "docker-compose.yml").read_text()
    assert "change-me" not in text
    for name, svc in SERVICES.items():
        for key, value in svc.get("environment", {}).items():
            if any(w in key for w in ("PASSWORD", "SECRET")) or "PASSWORD" in str(value):
                with pytest.raises(KeyError, match="first-run"):
                    interpolate(str(value), {})
                assert VAR.search(str(value)), f"{name}: {key} is written in the file"
    assert not (ROOT / "deploy/zenoh/credentials.txt").exists()


def test_the_generated_secrets_fit_together_and_would_start_the_server(checkout, monkeypatch):
    env = env_file(checkout)
    creds = credentials(checkout / "deploy/secrets")
    backend = environment("backend", env)
    db = environment("db", env)
    url = backend["MOWFLEET_DATABASE_URL"]
    assert url.split("://", 1)[1].split("@")[0] == f"{db['POSTGRES_USER']}:{db['POSTGRES_PASSWORD']}"
    assert backend["MOWFLEET_ZENOH_PASSWORD"] == creds[backend["MOWFLEET_ZENOH_USER"]]
    for key, value in backend.items():
        if "_TLS_" in key:  # the container's path of a mounted file, on this machine
            value = str(_host_path("backend", value, checkout))
        monkeypatch.setenv(key, value)
    assert problems(Settings()) == []
    for name, svc in SERVICES.items():
        if (svc.get("command") or [None])[0] == "mower-agent":
            mower = environment(name, env)
            assert mower["MOWER_ZENOH_PASSWORD"] == creds[mower["MOWER_ZENOH_USER"]]
    # a second run does not overwrite the first one's secrets
    with pytest.raises(subprocess.CalledProcessError):
        first_run(checkout)


def _host_path(service: str, path: str, checkout: Path) -> Path:
    """Where a container path of a service's bind mounts is on the host (in `checkout`)."""
    mounts = [(v.split(":")[1], v.split(":")[0]) for v in SERVICES[service].get("volumes", [])]
    for inside, host in sorted(mounts, key=lambda m: -len(m[0])):  # the deepest mount wins
        if host.startswith("./") and path.startswith(inside + "/"):
            return checkout / host.removeprefix("./") / path.removeprefix(inside + "/")
    raise AssertionError(f"{service}: {path} is not in a bind mount")


def test_every_tls_file_named_in_the_deployment_is_made_by_first_run(checkout):
    tls = ROUTER["transport"]["link"]["tls"]
    assert tls["enable_mtls"] is True
    for path in tls.values():
        if isinstance(path, str):
            assert path.startswith(MOUNTED_SECRETS)
            assert _host_path("zenoh", path, checkout).is_file(), path
    for name, svc in SERVICES.items():
        for key, value in svc.get("environment", {}).items():
            if "_TLS_" in key:
                assert _host_path(name, str(value), checkout).is_file(), (name, key)
        cmd = svc.get("command") or []
        if cmd and cmd[0] == "mower-agent":
            mower_id = cmd[cmd.index("--id") + 1]
            assert svc["environment"]["MOWER_ZENOH_TLS_CERT"].endswith(f"/{mower_id}.pem")


def test_router_authenticates_every_user_and_denies_by_default(checkout):
    creds = credentials(checkout / "deploy/secrets")
    acl = ROUTER["access_control"]
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert ROUTER["scouting"]["multicast"]["enabled"] is False
    usernames = {u for s in acl["subjects"] for u in s["usernames"]}
    assert usernames <= creds.keys()
    assert SERVICES["backend"]["environment"]["MOWFLEET_ZENOH_USER"] in usernames
    # each subject is one user known by both its password and its certificate
    for subject in acl["subjects"]:
        assert subject["usernames"] == subject["cert_common_names"] == [subject["id"]]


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
        assert cmd[cmd.index("--zenoh") + 1] == "tls/zenoh:7447"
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
