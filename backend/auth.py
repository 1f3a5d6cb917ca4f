"""Security in one module: password hashing, bearer tokens, roles, login rate limiting."""

from __future__ import annotations

import os
import secrets
import uuid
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


_dummy_hash: tuple[object, str] | None = None


def verify_unknown_user(password: str) -> bool:
    """As long as checking a real user's password (a hash of the current cost is verified), and always
    False: the time a refused login takes does not tell whether the username exists."""
    global _dummy_hash
    if _dummy_hash is None or _dummy_hash[0] is not _hasher:
        _dummy_hash = (_hasher, _hasher.hash(secrets.token_urlsafe(16)))
    verify_password(password, _dummy_hash[1])
    return False


@dataclass(frozen=True)
class TokenClaims:
    subject: str  # the user's uid, never reused (a user made again under the same name has another)
    username: str  # for display; the subject is what counts
    role: Role
    jti: str
    generation: int
    expires_at: datetime


class TokenError(Exception):
    pass


def create_token(
    secret: str, uid: str, username: str, role: Role, generation: int, minutes: int
) -> tuple[str, datetime]:
    expires = datetime.now(UTC) + timedelta(minutes=minutes)
    payload = {
        "sub": uid,
        "name": username,
        "role": role.value,
        "gen": generation,
        "jti": uuid.uuid4().hex,
        "exp": expires,
        "iat": datetime.now(UTC),
    }
    return jwt.encode(payload, secret, algorithm=ALGORITHM), expires


def decode_token(secret: str, token: str) -> TokenClaims:
    try:
        data = jwt.decode(
            token, secret, algorithms=[ALGORITHM], options={"require": ["exp", "sub", "jti", "name"]}
        )
        return TokenClaims(
            subject=str(data["sub"]),
            username=str(data["name"]),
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
    tmp.unlink(missing_ok=True)
    # created owner-only: the key is never readable by others, not even between write and rename
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key)
    tmp.replace(path)
    return key
