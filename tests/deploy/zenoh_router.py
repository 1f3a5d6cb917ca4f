"""The deployment's Zenoh router (deploy/zenoh/router.json5) in zenoh-python router mode on 127.0.0.1,
with secrets made by deploy/first-run.sh for the test (nothing secret is committed)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import zenoh

from protocol.zenoh_config import TlsFiles

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "deploy/zenoh/router.json5"
FIRST_RUN = ROOT / "deploy/first-run.sh"
MAKE_CERTS = ROOT / "deploy/make-certs.sh"
MOUNTED_SECRETS = "/etc/zenoh/secrets"


def first_run(checkout: Path) -> Path:
    """Runs deploy/first-run.sh for a checkout at `checkout`; returns its deploy/secrets directory."""
    subprocess.run([str(FIRST_RUN), str(checkout)], check=True, capture_output=True, text=True)
    return checkout / "deploy" / "secrets"


def env_file(checkout: Path) -> dict[str, str]:
    lines = (checkout / ".env").read_text().splitlines()
    return dict(line.split("=", 1) for line in lines if "=" in line)


def credentials(secrets: Path) -> dict[str, str]:
    return dict(line.split(":", 1) for line in (secrets / "credentials.txt").read_text().split() if line)


def client_tls(secrets: Path, name: str | None) -> TlsFiles:
    """The CA of the deployment, and `name`'s certificate (None: no certificate of its own)."""
    tls = secrets / "tls"
    if name is None:
        return TlsFiles(str(tls / "ca.pem"))
    return TlsFiles(str(tls / "ca.pem"), str(tls / f"{name}.pem"), str(tls / f"{name}-key.pem"))


def open_router(port: int, secrets: Path, overrides: list[tuple[str, str]] = ()) -> zenoh.Session:
    """The committed configuration, with only its listen address and secrets path moved for the test;
    `overrides`: (key, JSON5 value) as zenohd's `--cfg KEY:VALUE` gives them (docker-compose.yml's
    second router)."""
    text = CONFIG.read_text()
    assert "tls/0.0.0.0:7447" in text and MOUNTED_SECRETS in text
    text = text.replace("tls/0.0.0.0:7447", f"tls/127.0.0.1:{port}")
    text = text.replace(MOUNTED_SECRETS, str(secrets))
    cfg = zenoh.Config.from_json5(text)
    for key, value in overrides:
        cfg.insert_json5(key, value)
    return zenoh.open(cfg)


def cfg_overrides(command: list[str]) -> list[tuple[str, str]]:
    """The `--cfg KEY:VALUE` pairs of a zenohd command line."""
    pairs = [command[i + 1] for i, arg in enumerate(command) if arg == "--cfg"]
    return [(p.split(":", 1)[0], p.split(":", 1)[1]) for p in pairs]
