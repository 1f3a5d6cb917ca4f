"""docker-compose.yml cannot run here (no Docker engine), so its wiring is checked against the code,
and against the secrets deploy/first-run.sh makes."""

import ipaddress
import json
import re
import shutil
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


REPLICAS = sorted(n for n, s in SERVICES.items() if (s.get("command") or [None])[:2] == ["mowfleet", "serve"])
ROUTERS = ["zenoh-1", "zenoh-2"]
NGINX_CONF = ROOT / "deploy/nginx/nginx.conf"


def test_the_deployment_has_its_parts():
    assert {"db", "proxy", *ROUTERS} <= SERVICES.keys()
    assert REPLICAS == ["backend-1", "backend-2"]
    assert any(s.get("command", [None])[0] == "mower-agent" for s in SERVICES.values())


def _router_endpoints(spec: str) -> list[tuple[str, str]]:
    """(router service, port) of each tls/ endpoint of a comma-separated list."""
    out = []
    for ep in spec.split(","):
        assert ep.startswith("tls/"), ep  # the fleet link is encrypted
        host, port = ep.removeprefix("tls/").split(":")
        out.append((host, port))
    return out


def test_backend_environment_names_are_real_settings():
    known = {f"MOWFLEET_{name.upper()}" for name in Settings.model_fields}
    firsts = set()
    for name in REPLICAS:
        env = SERVICES[name]["environment"]
        assert set(env) <= known, set(env) - known
        assert env["MOWFLEET_DATABASE_URL"].startswith("postgresql+psycopg://")
        assert "@db:5432/" in env["MOWFLEET_DATABASE_URL"]
        assert env["MOWFLEET_ZENOH_MODE"] == "client"
        assert env["MOWFLEET_REPLICA_ID"] == name
        # each replica knows both routers, on the port they listen on
        routers = _router_endpoints(env["MOWFLEET_ZENOH_CONNECT"])
        assert sorted(h for h, _ in routers) == ROUTERS
        for _, port in routers:
            assert [e for e in ROUTER["listen"]["endpoints"] if e.endswith(f":{port}")] == [
                f"tls/0.0.0.0:{port}"
            ]
        firsts.add(routers[0][0])
    assert firsts == set(ROUTERS)  # each starts on another router: the mesh carries their traffic
    # one signing key and one admin for all: a token from one replica works on the other
    for key in ("MOWFLEET_SECRET_KEY", "MOWFLEET_ADMIN_PASSWORD", "MOWFLEET_DATABASE_URL"):
        assert len({SERVICES[n]["environment"][key] for n in REPLICAS}) == 1, key


def test_the_second_router_runs_the_same_configuration_joined_to_the_first():
    first, second = SERVICES["zenoh-1"], SERVICES["zenoh-2"]
    assert first["image"] == second["image"] and first["volumes"] == second["volumes"]
    assert second["command"][:2] == first["command"] == ["-c", "/etc/zenoh/router.json5"]
    cmd = second["command"]
    pairs = dict(cmd[i + 1].split(":", 1) for i, a in enumerate(cmd) if a == "--cfg")
    assert json.loads(pairs["connect/endpoints"]) == ["tls/zenoh-1:7447"]
    assert json.loads(pairs["transport/auth/usrpwd/user"]) == "router"
    assert "ZENOH_ROUTER_PASSWORD" in pairs["transport/auth/usrpwd/password"]
    assert set(pairs) == {"connect/endpoints", "transport/auth/usrpwd/user", "transport/auth/usrpwd/password"}


def test_database_credentials_match():
    db_env = SERVICES["db"]["environment"]
    for name in REPLICAS:
        url = SERVICES[name]["environment"]["MOWFLEET_DATABASE_URL"]
        user, rest = url.removeprefix("postgresql+psycopg://").split(":", 1)
        assert user == db_env["POSTGRES_USER"]
        assert url.endswith("/" + db_env["POSTGRES_DB"])
        assert rest.split("@")[0] == db_env["POSTGRES_PASSWORD"]


def _nginx_blocks() -> tuple[list[str], list[str]]:
    """The upstream servers and the listen addresses of the proxy's configuration."""
    text = re.sub(r"#[^\n]*", "", NGINX_CONF.read_text())
    upstream = re.search(r"upstream\s+backends\s*\{([^}]*)\}", text)
    assert upstream, "no upstream backends in the nginx configuration"
    servers = re.findall(r"server\s+([^\s;]+)", upstream.group(1))
    return servers, re.findall(r"listen\s+([^\s;]+)", text)


def test_the_proxy_serves_every_replica_on_the_published_port():
    proxy = SERVICES["proxy"]
    assert "./deploy/nginx/nginx.conf:/etc/nginx/nginx.conf:ro" in proxy["volumes"]
    assert set(proxy["depends_on"]) == set(REPLICAS)
    servers, listens = _nginx_blocks()
    wanted = []
    for name in REPLICAS:
        backend = SERVICES[name]
        assert "ports" not in backend  # reached through the proxy only
        cmd = backend["command"]
        assert cmd[:2] == ["mowfleet", "serve"] and cmd[cmd.index("--host") + 1] == "0.0.0.0"
        wanted.append(f"{name}:{cmd[cmd.index('--port') + 1]}")
    assert sorted(servers) == sorted(wanted)
    assert listens == ["8000"] and "8000:8000" in proxy["ports"]
    text = NGINX_CONF.read_text()
    for line in (
        "proxy_set_header Upgrade $http_upgrade;",
        "proxy_set_header Connection $connection_upgrade;",
    ):
        assert line in text  # the live WebSocket goes through


def test_the_backends_believe_only_the_proxy_about_who_the_client_is():
    """The login limit and the audit log count by the client's address: the replicas take it from the
    proxy's X-Forwarded-For (which nginx appends to), and from nobody else on the network."""
    proxy_ip = ipaddress.ip_address(SERVICES["proxy"]["networks"]["default"]["ipv4_address"])
    (pool,) = COMPOSE["networks"]["default"]["ipam"]["config"]
    assert proxy_ip in ipaddress.ip_network(pool["subnet"])
    assert proxy_ip not in ipaddress.ip_network(pool["ip_range"])  # never given to another container
    for name in REPLICAS:
        trusted = SERVICES[name]["environment"]["MOWFLEET_FORWARDED_ALLOW_IPS"]
        assert Settings(forwarded_allow_ips=trusted).forwarded_allow_ips == str(proxy_ip)
    assert "proxy_set_header X-Forwarded-For $proxy_add_x_forwarded_for;" in NGINX_CONF.read_text()


def test_the_proxy_configuration_is_valid_for_nginx(tmp_path):
    """Debian's nginx (`make proxy`) checks the committed file, with the replicas' names as addresses here."""
    nginx = shutil.which("nginx") or "/usr/sbin/nginx"
    assert Path(nginx).exists(), "nginx is not installed: `make proxy` installs Debian's"
    text = NGINX_CONF.read_text()
    for name in REPLICAS:
        text = text.replace(f"server {name}:", "server 127.0.0.1:")
    text = text.replace("listen 8000;", "listen 127.0.0.1:8000;")
    conf = tmp_path / "nginx.conf"
    conf.write_text(text)
    r = subprocess.run(
        [
            nginx,
            "-t",
            "-c",
            str(conf),
            "-p",
            str(tmp_path),
            "-g",
            f"pid {tmp_path}/nginx.pid; error_log stderr;",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert "test is successful" in r.stderr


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
    backend = environment("backend-1", env)
    assert backend["MOWFLEET_ZENOH_PASSWORD"] == environment("backend-2", env)["MOWFLEET_ZENOH_PASSWORD"]
    db = environment("db", env)
    url = backend["MOWFLEET_DATABASE_URL"]
    assert url.split("://", 1)[1].split("@")[0] == f"{db['POSTGRES_USER']}:{db['POSTGRES_PASSWORD']}"
    assert backend["MOWFLEET_ZENOH_PASSWORD"] == creds[backend["MOWFLEET_ZENOH_USER"]]
    for key, value in backend.items():
        if "_TLS_" in key:  # the container's path of a mounted file, on this machine
            value = str(_host_path("backend-1", value, checkout))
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
            for router in ROUTERS:
                assert _host_path(router, path, checkout).is_file(), path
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
    usernames = {u for s in acl["subjects"] for u in s.get("usernames", [])}
    assert usernames <= creds.keys()
    for name in REPLICAS:
        assert SERVICES[name]["environment"]["MOWFLEET_ZENOH_USER"] in usernames
    # each subject is one user known by both its password and its certificate; the other router of the
    # mesh by the routers' certificate (the one it joins has no password to show)
    for subject in acl["subjects"]:
        if subject["id"] == "router":
            assert subject == {"id": "router", "cert_common_names": ["router"]}
        else:
            assert subject["usernames"] == subject["cert_common_names"] == [subject["id"]]
    assert "router" in creds  # zenoh-2 logs in to zenoh-1 as user router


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
        assert cmd[cmd.index("--zenoh") + 1] == "tls/zenoh-1:7447,tls/zenoh-2:7447"  # both routers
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
