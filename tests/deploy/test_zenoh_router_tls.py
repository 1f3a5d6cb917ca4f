"""The fleet link is encrypted: the deployment's router speaks only TLS, backend and mowers check its
certificate, and it accepts only clients with a certificate of the deployment's CA."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest
import zenoh

from protocol import keys
from protocol.zenoh_config import TlsFiles, session_config
from tests.deploy.zenoh_router import MAKE_CERTS, client_tls, credentials, first_run, open_router
from tests.support.ports import free_port


@pytest.fixture(scope="module")
def secrets(tmp_path_factory) -> Path:
    return first_run(tmp_path_factory.mktemp("deployment"))


@pytest.fixture(scope="module")
def stranger(tmp_path_factory) -> Path:
    """Another CA with a certificate named like the deployment's backend and router."""
    d = tmp_path_factory.mktemp("stranger")
    subprocess.run([str(MAKE_CERTS), str(d), "--client", "backend"], check=True, capture_output=True)
    return d


@pytest.fixture
def port(secrets):
    p = free_port()
    r = open_router(p, secrets)
    yield p
    r.close()


def connect(endpoint: str, tls: TlsFiles | None, password: str) -> None:
    """Opens and closes a backend session; raises zenoh.ZError when the router refuses it."""
    zenoh.open(
        session_config("client", connect=[endpoint], user="backend", password=password, tls=tls)
    ).close()


def test_the_backend_with_its_certificate_connects(port, secrets):
    connect(f"tls/127.0.0.1:{port}", client_tls(secrets, "backend"), credentials(secrets)["backend"])


def test_a_plaintext_client_is_refused(port, secrets):
    with pytest.raises(zenoh.ZError):
        connect(f"tcp/127.0.0.1:{port}", None, credentials(secrets)["backend"])


def test_a_client_without_a_certificate_is_refused(port, secrets):
    with pytest.raises(zenoh.ZError):
        connect(f"tls/127.0.0.1:{port}", client_tls(secrets, None), credentials(secrets)["backend"])


def test_a_client_with_a_certificate_of_another_ca_is_refused(port, secrets, stranger):
    tls = TlsFiles(
        str(secrets / "tls/ca.pem"), str(stranger / "backend.pem"), str(stranger / "backend-key.pem")
    )
    with pytest.raises(zenoh.ZError):
        connect(f"tls/127.0.0.1:{port}", tls, credentials(secrets)["backend"])


def test_a_router_the_client_cannot_verify_is_refused(port, secrets, stranger):
    """A client that trusts another CA does not talk to this router (nor this one to an impostor)."""
    tls = TlsFiles(
        str(stranger / "ca.pem"), str(secrets / "tls/backend.pem"), str(secrets / "tls/backend-key.pem")
    )
    with pytest.raises(zenoh.ZError):
        connect(f"tls/127.0.0.1:{port}", tls, credentials(secrets)["backend"])


def test_a_router_certificate_for_another_name_is_refused(tmp_path):
    """A certificate of the right CA that does not name the address asked for is not the router's
    (the deployment's names 127.0.0.1, and that router is accepted in the tests above)."""
    certs = tmp_path / "certs"
    subprocess.run(
        [str(MAKE_CERTS), str(certs), "--router-name", "fleet.example.org", "--client", "sim-1"],
        check=True,
        capture_output=True,
    )
    p = free_port()
    router_tls = TlsFiles(str(certs / "ca.pem"), str(certs / "router.pem"), str(certs / "router-key.pem"))
    router = zenoh.open(session_config("router", listen=[f"tls/127.0.0.1:{p}"], tls=router_tls))
    try:
        mower = TlsFiles(str(certs / "ca.pem"), str(certs / "sim-1.pem"), str(certs / "sim-1-key.pem"))
        with pytest.raises(zenoh.ZError):
            zenoh.open(session_config("client", connect=[f"tls/127.0.0.1:{p}"], tls=mower)).close()
    finally:
        router.close()


def test_messages_cross_the_tls_link(port, secrets):
    creds = credentials(secrets)
    sessions = [
        zenoh.open(
            session_config(
                "client",
                connect=[f"tls/127.0.0.1:{port}"],
                user=name,
                password=creds[name],
                tls=client_tls(secrets, name),
            )
        )
        for name in ("backend", "sim-1")
    ]
    backend, mower = sessions
    try:
        got: list[bytes] = []
        backend.declare_subscriber(keys.ALL_TELEMETRY, lambda s: got.append(s.payload.to_bytes()))
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            mower.put(keys.telemetry("sim-1"), b"over tls")
            time.sleep(0.2)
        assert got and got[0] == b"over tls"
    finally:
        for s in sessions:
            s.close()


def test_the_session_configuration_names_what_tls_needs(tmp_path):
    with pytest.raises(ValueError, match="CA certificate"):
        session_config("client", connect=["tls/127.0.0.1:7447"])
    with pytest.raises(ValueError, match="tcp/HOST:PORT or tls/HOST:PORT"):
        session_config("client", connect=["udp/127.0.0.1:7447"])
    with pytest.raises(ValueError, match="not a readable file"):
        session_config("client", connect=["tls/127.0.0.1:7447"], tls=TlsFiles(str(tmp_path / "none.pem")))
    with pytest.raises(ValueError, match="needs a certificate and key"):
        session_config("peer", listen=["tls/127.0.0.1:7447"], tls=TlsFiles(str(__file__)))
