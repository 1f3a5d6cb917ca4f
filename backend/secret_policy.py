"""What `mowfleet serve` refuses to start with: secrets anyone could know (and TLS set up by halves).

A signing key shorter than 32 bytes can be searched for; a key, admin password or Zenoh password that is
written anywhere in the repository (an example, a test, an old default) is public. Both would let a
stranger sign tokens or log in, so the server does not start with them.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterable
from pathlib import Path

from backend.config import REPO_ROOT, Settings
from protocol.zenoh_config import endpoints

MIN_SECRET_KEY_BYTES = 32
MIN_ADMIN_PASSWORD_CHARS = 12

# Defaults that were once committed (docker-compose.yml, deploy/zenoh/credentials.txt): public for ever,
# even where the repository's files are not at hand (an installed package, a container image).
PUBLISHED = (
    "change-me-to-a-long-random-string",
    "change-me-admin",
    "change-me-db",
    "change-me-backend",
    "change-me-sim-1",
    "change-me-sim-2",
)

# Never committed: made on the machine by deploy/first-run.sh, or the server's own state.
_SKIP_DIRS = {".git", ".venv", "node_modules", "dist", "data", "__pycache__", "test-artifacts", "secrets"}
_SKIP_DIRS |= {".pytest_cache", ".ruff_cache", ".hypothesis", "build"}
_SKIP_FILES = {".env"}
_MAX_FILE_BYTES = 4 * 1024 * 1024


def _tracked_files(root: Path) -> list[Path] | None:
    """The repository's committed files, if it is a git checkout with git at hand."""
    if not (root / ".git").exists():
        return None
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "ls-files", "-z"], capture_output=True, timeout=10, check=True
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return [root / name for name in out.decode("utf-8", "replace").split("\0") if name]


def _walked_files(root: Path) -> Iterable[Path]:
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if d not in _SKIP_DIRS and not d.endswith(".egg-info")]
        for name in filenames:
            if name not in _SKIP_FILES:
                yield Path(dirpath) / name


def committed(values: Iterable[str], root: Path = REPO_ROOT) -> set[str]:
    """Which of these values are written in the repository (or were once committed as defaults)."""
    wanted = {v for v in values if v}
    found = {v for v in wanted if v in PUBLISHED}
    needles = {v: v.encode() for v in wanted - found}
    if not needles:
        return found
    files = _tracked_files(root)
    for path in files if files is not None else _walked_files(root):
        try:
            if path.stat().st_size > _MAX_FILE_BYTES:
                continue
            data = path.read_bytes()
        except OSError:
            continue
        for value, needle in list(needles.items()):
            if needle in data:
                found.add(value)
                del needles[value]
        if not needles:
            break
    return found


def tls_problems(settings: Settings) -> list[str]:
    """A TLS fleet link configured by halves."""
    try:
        tls = settings.zenoh_tls()
        if tls is not None:
            tls.check()
    except ValueError as exc:
        return [f"{exc} (MOWFLEET_ZENOH_TLS_ROOT_CA, _CERT, _KEY)"]
    endpoint = settings.zenoh_connect if settings.zenoh_mode == "client" else settings.zenoh_listen
    if any(e.startswith("tls/") for e in endpoints(endpoint)) and tls is None:
        return [f"zenoh endpoint {endpoint} needs MOWFLEET_ZENOH_TLS_ROOT_CA (the router's CA certificate)"]
    if settings.zenoh_mode == "peer" and endpoint.startswith("tls/") and tls is not None and not tls.cert:
        return [f"listening on {endpoint} needs MOWFLEET_ZENOH_TLS_CERT and MOWFLEET_ZENOH_TLS_KEY"]
    return []


def problems(settings: Settings, root: Path = REPO_ROOT) -> list[str]:
    """What is wrong with the configured secrets, one line each (empty: fine). Unset secrets are fine:
    the server generates its own."""
    out = tls_problems(settings)
    key, admin, zenoh = settings.secret_key, settings.admin_password, settings.zenoh_password
    if key and len(key.encode()) < MIN_SECRET_KEY_BYTES:
        out.append(
            f"MOWFLEET_SECRET_KEY is {len(key.encode())} bytes; it needs at least {MIN_SECRET_KEY_BYTES} "
            "random bytes (e.g. `openssl rand -base64 48`), or leave it unset to have one generated"
        )
    if admin and len(admin) < MIN_ADMIN_PASSWORD_CHARS:
        out.append(f"MOWFLEET_ADMIN_PASSWORD needs at least {MIN_ADMIN_PASSWORD_CHARS} characters")
    public = committed([key, admin, zenoh], root)
    for name, value in (
        ("MOWFLEET_SECRET_KEY", key),
        ("MOWFLEET_ADMIN_PASSWORD", admin),
        ("MOWFLEET_ZENOH_PASSWORD", zenoh),
    ):
        if value and value in public:
            out.append(
                f"{name} is a value written in the mowfleet repository, so it is public: "
                "set a random one (deploy/first-run.sh makes them)"
            )
    return out
