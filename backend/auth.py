"""Security in one module: password hashing, bearer tokens, roles, login rate limiting."""

from __future__ import annotations

import secrets
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from enum import StrEnum
from pathlib import Path

import jwt
from pwdlib import PasswordHash
from pwdlib.hashers.argon2 import Argon2Hasher

_hasher = PasswordHash.recommended()  # Argon2id, 64 MiB, 3 passes
ALGORITHM = "HS256"


def configure_hashing(time_cost: int, memory_kib: int) -> None:
    """Argon2id cost of new hashes (existing hashes carry their own parameters and still verify)."""
    global _hasher
    _hasher = PasswordHash((Argon2Hasher(time_cost=time_cost, memory_cost=memory_kib),))


class Role(StrEnum):
    viewer = "viewer"
    operator = "operator"
    admin = "admin"

    @property
    def rank(self) -> int:
        return {"viewer": 0, "operator": 1, "admin": 2}[self.value]

    def allows(self, needed: Role) -> bool:
        return self.rank >= needed.rank


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def verify_password(password: str, password_hash: str) -> bool:
    try:
        return _hasher.verify(password, password_hash)
    except Exception:
        return False


@dataclass(frozen=True)
class TokenClaims:
    username: str
    role: Role
    jti: str
    generation: int
    expires_at: datetime


class TokenError(Exception):
    pass


def create_token(
    secret: str, username: str, role: Role, generation: int, minutes: int
) -> tuple[str, datetime]:
    expires = datetime.now(UTC) + timedelta(minutes=minutes)
    payload = {
        "sub": username,
        "role": role.value,
        "gen": generation,
        "jti": uuid.uuid4().hex,
        "exp": expires,
        "iat": datetime.now(UTC),
    }
    return jwt.encode(payload, secret, algorithm=ALGORITHM), expires


def decode_token(secret: str, token: str) -> TokenClaims:
    try:
        data = jwt.decode(token, secret, algorithms=[ALGORITHM], options={"require": ["exp", "sub", "jti"]})
        return TokenClaims(
            username=str(data["sub"]),
            role=Role(data["role"]),
            jti=str(data["jti"]),
            generation=int(data.get("gen", 0)),
            expires_at=datetime.fromtimestamp(data["exp"], UTC),
        )
    except jwt.ExpiredSignatureError as exc:
        raise TokenError("token has expired; log in again") from exc
    except (jwt.InvalidTokenError, KeyError, ValueError) as exc:
        raise TokenError("invalid token") from exc


def load_or_create_secret(configured: str, data_dir: Path) -> str:
    """The signing key: configured, or generated once and kept (mode 600) so tokens survive a restart."""
    if configured:
        return configured
    path = data_dir / "secret_key"
    if path.exists():
        return path.read_text().strip()
    data_dir.mkdir(parents=True, exist_ok=True)
    key = secrets.token_urlsafe(48)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(key)
    tmp.chmod(0o600)
    tmp.replace(path)
    return key


class LoginRateLimiter:
    """At most ``per_minute`` failed-or-not login attempts per client and per username in a sliding minute."""

    def __init__(self, per_minute: int, clock=time.monotonic) -> None:
        self.per_minute = per_minute
        self.clock = clock
        self._hits: dict[str, deque[float]] = {}
        self._lock = threading.Lock()

    def allow(self, *keys: str) -> bool:
        now = self.clock()
        with self._lock:
            ok = True
            for key in keys:
                q = self._hits.setdefault(key, deque())
                while q and now - q[0] > 60.0:
                    q.popleft()
                if len(q) >= self.per_minute:
                    ok = False
            if ok:
                for key in keys:
                    self._hits[key].append(now)
            if len(self._hits) > 10_000:  # forget idle keys
                for key in [k for k, q in self._hits.items() if not q or now - q[-1] > 60.0]:
                    del self._hits[key]
            return ok
