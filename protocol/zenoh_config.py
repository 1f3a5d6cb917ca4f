"""Zenoh session configuration in one place: multicast scouting always off, explicit TCP or TLS endpoints.

TLS (``tls/HOST:PORT``): the router's certificate is checked against ``TlsFiles.root_ca`` and must name
HOST. A client that also has a certificate and key presents them (mutual TLS: a router with
``require_client_cert`` refuses clients without a certificate its CA signed). A listening session
(router, peer) presents its certificate and key.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import zenoh

SCHEMES = ("tcp/", "tls/")


@dataclass(frozen=True)
class TlsFiles:
    root_ca: str  # PEM of the CA that signed the router's certificate (and, with mutual TLS, the clients')
    cert: str = ""  # our own certificate (PEM): a client's for mutual TLS, a listener's always
    key: str = ""  # its private key (PEM)
    require_client_cert: bool = False  # listening: refuse clients without a certificate of root_ca

    def check(self) -> None:
        if bool(self.cert) != bool(self.key):
            raise ValueError("zenoh TLS: a certificate needs its key and a key its certificate")
        for what, path in (("CA certificate", self.root_ca), ("certificate", self.cert), ("key", self.key)):
            if path and not os.path.isfile(path):
                raise ValueError(f"zenoh TLS: {what} {path!r} is not a readable file")


def endpoints(spec: str) -> list[str]:
    """The endpoints of a setting or option: one, or several separated by commas (a client connects to the
    first it reaches and, when that one is lost, to the next: the routers of a mesh)."""
    return [e.strip() for e in spec.split(",") if e.strip()]


def tls_files(root_ca: str = "", cert: str = "", key: str = "") -> TlsFiles | None:
    """TlsFiles from settings or environment variables: None when no CA is configured."""
    if not root_ca:
        if cert or key:
            raise ValueError("zenoh TLS: a certificate or key was given without the CA certificate")
        return None
    return TlsFiles(root_ca, cert, key)


def session_config(
    mode: str,
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    user: str = "",
    password: str = "",
    tls: TlsFiles | None = None,
) -> zenoh.Config:
    if mode not in ("peer", "client", "router"):
        raise ValueError(f"zenoh mode must be peer, client or router, got {mode!r}")
    listen, connect = listen or [], connect or []
    for ep in listen + connect:
        if not ep.startswith(SCHEMES):
            raise ValueError(f"zenoh endpoint must be tcp/HOST:PORT or tls/HOST:PORT, got {ep!r}")
    uses_tls = any(ep.startswith("tls/") for ep in listen + connect)
    if uses_tls and tls is None:
        raise ValueError(
            "a tls/ zenoh endpoint needs the CA certificate (and for listening a certificate and key)"
        )
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(listen))
    cfg.insert_json5("connect/endpoints", json.dumps(connect))
    # detect a dead transport within 3 s instead of the 10 s default
    cfg.insert_json5("transport/link/tx/lease", "3000")
    cfg.insert_json5("transport/link/tx/keep_alive", "4")
    if user:
        cfg.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        cfg.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    if tls is not None and uses_tls:
        tls.check()
        if any(ep.startswith("tls/") for ep in listen) and not tls.cert:
            raise ValueError("zenoh TLS: listening on a tls/ endpoint needs a certificate and key")
        section: dict[str, object] = {"root_ca_certificate": tls.root_ca, "verify_name_on_connect": True}
        if tls.cert:
            section |= {"connect_certificate": tls.cert, "connect_private_key": tls.key}
            section |= {"listen_certificate": tls.cert, "listen_private_key": tls.key}
        # a client presents its certificate only with mTLS on; a listener then also asks for one
        section["enable_mtls"] = bool(tls.cert) if not listen else tls.require_client_cert
        cfg.insert_json5("transport/link/tls", json.dumps(section))
    return cfg
