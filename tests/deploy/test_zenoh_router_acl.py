"""The deployment's Zenoh router authenticates every session and confines each mower to its own key prefix."""

from __future__ import annotations

import time

import pytest
import zenoh

from protocol import keys
from protocol.zenoh_config import session_config
from tests.deploy.zenoh_router import client_tls, credentials, first_run, open_router
from tests.support.ports import free_port


def sent_until_heard(send, heard: list, timeout_s: float = 60.0) -> None:
    """Sends (``send()``: what must not arrive first, then what must) every 0.2 s until something arrives,
    then waits half a second more for anything late: a subscription or queryable takes a while to reach
    the router, longer on a loaded machine, and a fixed sleep before the first send can be too short."""
    deadline = time.monotonic() + timeout_s
    while not heard:
        assert time.monotonic() < deadline, "nothing the router lets through arrived"
        send()
        time.sleep(0.2)
    time.sleep(0.5)


@pytest.fixture(scope="module")
def secrets(tmp_path_factory):
    return first_run(tmp_path_factory.mktemp("deployment"))


@pytest.fixture
def router(secrets):
    port = free_port()
    r = open_router(port, secrets)
    creds = credentials(secrets)
    sessions: list[zenoh.Session] = []

    def client(user: str, password: str | None = None, cert: str | None = "") -> zenoh.Session:
        """A TLS client with `user`'s password and certificate (cert: another one's; None: none)."""
        s = zenoh.open(
            session_config(
                "client",
                connect=[f"tls/127.0.0.1:{port}"],
                user=user,
                password=creds.get(user, "") if password is None else password,
                tls=client_tls(secrets, user if cert == "" else cert),
            )
        )
        sessions.append(s)
        return s

    yield client
    for s in sessions:
        s.close()
    r.close()


def test_bad_credentials_are_refused(router):
    with pytest.raises(zenoh.ZError):
        router("sim-1", "not-the-password")
    with pytest.raises(zenoh.ZError):
        router("intruder", "whatever", cert="sim-1")


def test_a_mower_is_known_by_its_certificate_as_well_as_its_password(router):
    """sim-2's password with sim-1's certificate matches no policy: nothing it sends is heard."""
    backend = router("backend")
    heard: list[str] = []
    backend.declare_subscriber(keys.ALL_TELEMETRY, lambda s: heard.append(str(s.key_expr)))
    impostor = router("sim-2", cert="sim-1")
    real = router("sim-1")

    def send() -> None:
        impostor.put(keys.telemetry("sim-2"), b"impostor")
        impostor.put(keys.telemetry("sim-1"), b"impostor")
        real.put(keys.telemetry("sim-1"), b"real")

    sent_until_heard(send, heard)
    assert set(heard) == {keys.telemetry("sim-1")}


def test_a_mower_publishing_as_another_is_not_heard(router):
    backend = router("backend")
    heard: list[tuple[str, bytes]] = []
    backend.declare_subscriber(
        keys.ALL_TELEMETRY, lambda s: heard.append((str(s.key_expr), s.payload.to_bytes()))
    )
    m1 = router("sim-1")

    def send() -> None:
        m1.put(keys.telemetry("sim-2"), b"spoofed")
        m1.put(keys.event("sim-2"), b"spoofed")
        m1.put(keys.telemetry("sim-1"), b"mine")

    sent_until_heard(send, heard)
    assert set(heard) == {(keys.telemetry("sim-1"), b"mine")}


def test_only_the_backend_sends_missions_and_commands(router):
    backend = router("backend")
    m1 = router("sim-1")
    m2 = router("sim-2")
    asked: list[str] = []

    def answer(q):
        asked.append(str(q.key_expr))
        q.reply(q.key_expr, b'{"accepted": true}')
        q.drop()

    m1.declare_queryable(keys.cmd("sim-1"), answer)
    answers: list[bytes] = []

    # the backend's query is answered once the queryable has reached the router
    def ask() -> None:
        answers.extend(r.ok.payload.to_bytes() for r in backend.get(keys.cmd("sim-1"), timeout=2) if r.ok)

    sent_until_heard(ask, answers)
    assert answers == [b'{"accepted": true}']
    asked.clear()
    assert [r.ok.payload.to_bytes() for r in m2.get(keys.cmd("sim-1"), timeout=2) if r.ok] == []
    assert asked == []


def test_a_mower_cannot_listen_to_another_or_fake_the_server(router):
    m1 = router("sim-1")
    m2 = router("sim-2")
    heard: list[str] = []
    m2.declare_subscriber(keys.ALL_TELEMETRY, lambda s: heard.append(str(s.key_expr)))
    beats: list[bytes] = []
    m2.declare_subscriber(keys.SERVER_HEARTBEAT, lambda s: beats.append(s.payload.to_bytes()))
    backend = router("backend")

    def send() -> None:
        m1.put(keys.telemetry("sim-1"), b"private")
        m1.put(keys.SERVER_HEARTBEAT, b"fake")
        backend.put(keys.SERVER_HEARTBEAT, b"real")

    sent_until_heard(send, beats)
    assert heard == []
    assert set(beats) == {b"real"}
