"""Zenoh session configuration in one place: multicast scouting always off, explicit TCP endpoints."""

from __future__ import annotations

import json

import zenoh


def session_config(
    mode: str,
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    user: str = "",
    password: str = "",
) -> zenoh.Config:
    if mode not in ("peer", "client", "router"):
        raise ValueError(f"zenoh mode must be peer, client or router, got {mode!r}")
    for ep in (listen or []) + (connect or []):
        if not ep.startswith("tcp/"):
            raise ValueError(f"zenoh endpoint must be tcp/HOST:PORT, got {ep!r}")
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(listen or []))
    cfg.insert_json5("connect/endpoints", json.dumps(connect or []))
    # detect a dead transport within 3 s instead of the 10 s default
    cfg.insert_json5("transport/link/tx/lease", "3000")
    cfg.insert_json5("transport/link/tx/keep_alive", "4")
    if user:
        cfg.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        cfg.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    return cfg
