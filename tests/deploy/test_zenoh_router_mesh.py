"""The deployment's two Zenoh routers (docker-compose.yml's zenoh-1 and zenoh-2, the same committed
configuration, the second joined to the first) in zenoh-python router mode on 127.0.0.1: the mesh link is
authenticated like any client, it carries the fleet between clients of different routers, and each router
still confines each mower to its own key prefix."""

from __future__ import annotations

import time

import pytest
import yaml
import zenoh

from protocol import keys
from protocol.zenoh_config import session_config
from tests.deploy.test_compose_wiring import interpolate
from tests.deploy.test_zenoh_router_acl import sent_until_heard
from tests.deploy.zenoh_router import (
    ROOT,
    cfg_overrides,
    client_tls,
    credentials,
    env_file,
    first_run,
    open_router,
)
from tests.support.ports import free_port

SERVICES = yaml.safe_load((ROOT / "docker-compose.yml").read_text())["services"]


@pytest.fixture(scope="module")
def checkout(tmp_path_factory):
    root = tmp_path_factory.mktemp("deployment")
    first_run(root)
    return root


def second_router_overrides(checkout, first_port: int, password: str | None = None) -> list[tuple[str, str]]:
    """zenoh-2's --cfg pairs from docker-compose.yml, with the deployment's .env, zenoh-1 on 127.0.0.1."""
    env = env_file(checkout)
    if password is not None:
        env = {**env, "ZENOH_ROUTER_PASSWORD": password}
    command = [interpolate(str(a), env) for a in SERVICES["zenoh-2"]["command"]]
    assert command[:2] == SERVICES["zenoh-1"]["command"] == ["-c", "/etc/zenoh/router.json5"]
    pairs = cfg_overrides(command)
    assert ("connect/endpoints", '["tls/zenoh-1:7447"]') in pairs
    return [(k, v.replace("zenoh-1:7447", f"127.0.0.1:{first_port}")) for k, v in pairs]


@pytest.fixture
def mesh(checkout):
    secrets = checkout / "deploy/secrets"
    p1, p2 = free_port(), free_port()
    routers = [open_router(p1, secrets)]
    routers.append(open_router(p2, secrets, second_router_overrides(checkout, p1)))
    creds = credentials(secrets)
    sessions: list[zenoh.Session] = []

    def client(user: str, port: int) -> zenoh.Session:
        s = zenoh.open(
            session_config(
                "client",
                connect=[f"tls/127.0.0.1:{port}"],
                user=user,
                password=creds[user],
                tls=client_tls(secrets, user),
            )
        )
        sessions.append(s)
        return s

    yield client, p1, p2
    for s in sessions:
        s.close()
    for r in reversed(routers):
        r.close()


def test_a_mower_on_one_router_and_the_backend_on_the_other_hear_each_other(mesh):
    client, p1, p2 = mesh
    backend = client("backend", p1)
    heard: list[tuple[str, bytes]] = []
    backend.declare_subscriber(
        keys.ALL_TELEMETRY, lambda s: heard.append((str(s.key_expr), s.payload.to_bytes()))
    )
    m1 = client("sim-1", p2)
    beats: list[bytes] = []
    m1.declare_subscriber(keys.SERVER_HEARTBEAT, lambda s: beats.append(s.payload.to_bytes()))

    def send() -> None:
        m1.put(keys.telemetry("sim-2"), b"spoofed")  # another mower's prefix: refused by zenoh-2
        m1.put(keys.telemetry("sim-1"), b"mine")

    sent_until_heard(send, heard)
    assert set(heard) == {(keys.telemetry("sim-1"), b"mine")}
    sent_until_heard(lambda: backend.put(keys.SERVER_HEARTBEAT, b"beat"), beats)
    assert set(beats) == {b"beat"}


def test_the_backend_on_one_router_sends_missions_to_a_mower_on_the_other_no_mower_does(mesh):
    client, p1, p2 = mesh
    backend = client("backend", p1)
    m1 = client("sim-1", p2)
    m2 = client("sim-2", p1)
    asked: list[str] = []

    def answer(q):
        asked.append(str(q.key_expr))
        q.reply(q.key_expr, b'{"accepted": true}')
        q.drop()

    m1.declare_queryable(keys.cmd("sim-1"), answer)
    answers: list[bytes] = []
    sent_until_heard(
        lambda: answers.extend(
            r.ok.payload.to_bytes() for r in backend.get(keys.cmd("sim-1"), timeout=2) if r.ok
        ),
        answers,
    )
    assert answers == [b'{"accepted": true}']
    asked.clear()
    assert [r.ok.payload.to_bytes() for r in m2.get(keys.cmd("sim-1"), timeout=2) if r.ok] == []
    assert asked == []


def test_the_second_router_without_the_router_password_is_not_let_in(checkout):
    """zenoh-2 with a wrong password: its clients hear nothing from zenoh-1's, though each router works."""
    secrets = checkout / "deploy/secrets"
    p1, p2 = free_port(), free_port()
    first = open_router(p1, secrets)
    second = open_router(p2, secrets, second_router_overrides(checkout, p1, password="not-the-password"))
    creds = credentials(secrets)

    def client(user: str, port: int) -> zenoh.Session:
        cfg = session_config(
            "client",
            connect=[f"tls/127.0.0.1:{port}"],
            user=user,
            password=creds[user],
            tls=client_tls(secrets, user),
        )
        return zenoh.open(cfg)

    sessions = [client("backend", p1), client("sim-1", p2), client("sim-2", p1)]
    backend, m1, m2 = sessions
    try:
        heard: list[str] = []
        backend.declare_subscriber(keys.ALL_TELEMETRY, lambda s: heard.append(str(s.key_expr)))
        # a client of the same router is heard: the subscription is in place...
        sent_until_heard(lambda: m2.put(keys.telemetry("sim-2"), b"x"), heard)
        # ...and what the other router's client sends, while its own router is still up, never arrives
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline:
            m1.put(keys.telemetry("sim-1"), b"mine")
            time.sleep(0.2)
        assert keys.telemetry("sim-1") not in heard
    finally:
        for s in sessions:
            s.close()
        second.close()
        first.close()
