"""The deployment's Zenoh router (deploy/zenoh/router.json5) in zenoh-python router mode on 127.0.0.1."""

from __future__ import annotations

import socket
from pathlib import Path

import zenoh

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "deploy/zenoh/router.json5"
CREDENTIALS = ROOT / "deploy/zenoh/credentials.txt"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def credentials() -> dict[str, str]:
    return dict(line.split(":", 1) for line in CREDENTIALS.read_text().split() if line)


def open_router(port: int) -> zenoh.Session:
    """The committed configuration, with only its listen address and credentials path moved for the test."""
    text = CONFIG.read_text()
    assert "tcp/0.0.0.0:7447" in text and "/etc/zenoh/credentials.txt" in text
    text = text.replace("tcp/0.0.0.0:7447", f"tcp/127.0.0.1:{port}")
    text = text.replace("/etc/zenoh/credentials.txt", str(CREDENTIALS))
    return zenoh.open(zenoh.Config.from_json5(text))
