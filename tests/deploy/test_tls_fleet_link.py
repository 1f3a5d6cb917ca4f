"""The deployment's fleet link end to end: `mowfleet serve` and `mower-agent run` as processes, connected
through the committed router configuration over TLS with client certificates and generated secrets."""

from __future__ import annotations

import os
import secrets
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from tests.deploy.zenoh_router import credentials, first_run, open_router
from tests.support.ports import free_port
from tests.support.serve import HTTP_TIMEOUT_S, serve_backend
from tests.system.harness import wait_for

BIN = Path(sys.executable).parent


@pytest.fixture
def deployment(tmp_path):
    secrets_dir = first_run(tmp_path / "checkout")
    port = free_port()
    router = open_router(port, secrets_dir)
    yield secrets_dir, f"tls/127.0.0.1:{port}"
    router.close()


def test_backend_and_mower_meet_through_the_tls_router(deployment, tmp_path):
    secrets_dir, endpoint = deployment
    creds, tls = credentials(secrets_dir), secrets_dir / "tls"
    password = secrets.token_urlsafe(18)
    agent_env = {
        **os.environ,
        "MOWER_ZENOH_USER": "sim-1",
        "MOWER_ZENOH_PASSWORD": creds["sim-1"],
        "MOWER_ZENOH_TLS_ROOT_CA": str(tls / "ca.pem"),
        "MOWER_ZENOH_TLS_CERT": str(tls / "sim-1.pem"),
        "MOWER_ZENOH_TLS_KEY": str(tls / "sim-1-key.pem"),
    }
    backend = {
        "admin_password": password,
        "sim_mowers": "0",
        "zenoh_mode": "client",
        "zenoh_connect": endpoint,
        "zenoh_user": "backend",
        "zenoh_password": creds["backend"],
        "zenoh_tls_root_ca": str(tls / "ca.pem"),
        "zenoh_tls_cert": str(tls / "backend.pem"),
        "zenoh_tls_key": str(tls / "backend-key.pem"),
    }
    root = tmp_path / "backend"
    root.mkdir()
    with (
        serve_backend(root, database_url=f"sqlite:///{root / 'm.db'}", **backend) as base,
        (tmp_path / "agent.log").open("w") as log,
    ):
        agent = subprocess.Popen(
            [
                BIN / "mower-agent",
                "run",
                "--id",
                "sim-1",
                "--sim",
                "--zenoh",
                endpoint,
                "--state-dir",
                str(tmp_path / "agent"),
            ],
            env=agent_env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        try:
            token = httpx.post(
                f"{base}/api/v1/auth/token",
                data={"username": "admin", "password": password},
                timeout=HTTP_TIMEOUT_S,
            ).json()["access_token"]
            headers = {"Authorization": f"Bearer {token}"}

            def online() -> bool:
                r = httpx.get(f"{base}/api/v1/mowers/sim-1", headers=headers, timeout=HTTP_TIMEOUT_S)
                return r.status_code == 200 and r.json()["online"]

            # generous: the agent process starts (imports), then meets the backend through the router:
            # on a loaded machine that takes a minute or more
            assert wait_for(online, timeout=180, what="sim-1 online over TLS")
        finally:
            agent.terminate()
            agent.wait(15)


def test_the_agent_will_not_use_tls_without_the_ca(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("MOWER_ZENOH_TLS")}
    done = subprocess.run(
        [BIN / "mower-agent", "run", "--id", "m1", "--sim", "--zenoh", "tls/127.0.0.1:9"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and "MOWER_ZENOH_TLS_ROOT_CA" in done.stderr
