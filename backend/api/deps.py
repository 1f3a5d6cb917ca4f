"""Shared dependencies: the database session, the current user and role checks."""

from __future__ import annotations

from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from typing import Annotated

import anyio.to_thread
from fastapi import Depends, HTTPException, Request, status
from fastapi.security import OAuth2PasswordBearer
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.token_cache import TokenCache
from backend.auth import Role, TokenClaims, TokenError, decode_token
from backend.db.models import RevokedToken, User

oauth2_scheme = OAuth2PasswordBearer(tokenUrl="/api/v1/auth/token", auto_error=False)


READS = frozenset({"GET", "HEAD"})


async def get_db(request: Request) -> AsyncIterator[Session]:
    """A session per request, at most as many at once as the pool has connections.

    A request holds its connection from its first query until this closes it, across several hops
    between worker threads (auth, endpoint, response validation). Were more requests in flight than
    connections, every worker thread could end up waiting for a connection that only a waiting request
    would give back. So requests queue here, on the event loop, before they take a thread or a connection.
    """
    async with request.app.state.db_slots:
        # A read needs no transaction: in autocommit, PostgreSQL is spared the BEGIN and ROLLBACK round
        # trips that would otherwise be most of a small GET's time with the database.
        state = request.app.state
        db = (state.read_session_factory if request.method in READS else state.session_factory)()
        try:
            yield db
        finally:
            db.close()


DB = Annotated[Session, Depends(get_db)]


@dataclass(frozen=True)
class CurrentUser:
    username: str
    role: Role
    jti: str


def _unauthorized(message: str) -> HTTPException:
    return HTTPException(status.HTTP_401_UNAUTHORIZED, message, headers={"WWW-Authenticate": "Bearer"})


def token_claims(secret: str, token: str | None) -> TokenClaims:
    """The token's signed claims, or a 401 that says what is wrong with it."""
    if not token:
        raise _unauthorized("not authenticated: send a bearer token from POST /api/v1/auth/token")
    try:
        return decode_token(secret, token)
    except TokenError as exc:
        raise _unauthorized(str(exc)) from exc


def user_of(db: Session, claims: TokenClaims) -> CurrentUser:
    """The claims' user, if it still exists and the token is not revoked (one round trip: every request
    that misses the token cache pays for it)."""
    revoked = select(RevokedToken.jti).where(RevokedToken.jti == claims.jti).exists()
    row = db.execute(
        select(User.username, User.role, User.token_generation, revoked).where(User.uid == claims.subject)
    ).first()
    if row is None:
        raise _unauthorized("the user of this token no longer exists")
    username, role, generation, is_revoked = row
    if generation != claims.generation or is_revoked:
        raise _unauthorized("token has been revoked; log in again")
    return CurrentUser(username=username, role=Role(role), jti=claims.jti)


def authenticate_token(db: Session, secret: str, token: str | None) -> CurrentUser:
    return user_of(db, token_claims(secret, token))


async def get_current_user(
    request: Request, db: DB, token: Annotated[str | None, Depends(oauth2_scheme)]
) -> CurrentUser:
    """The token's user: from the token cache when it was checked moments ago, else from the database."""
    cache: TokenCache[CurrentUser] = request.app.state.token_cache
    if token and (user := cache.get(token)) is not None:
        return user
    claims = token_claims(request.app.state.secret_key, token)
    epoch = cache.epoch(claims.username)
    user = await anyio.to_thread.run_sync(user_of, db, claims)
    if token:  # always: token_claims refused a missing one
        cache.put(token, user, claims.expires_at.timestamp(), epoch)
    return user


def forget_tokens(request: Request, username: str) -> None:
    """After a commit that revokes tokens of `username`: no cached answer about them is used again."""
    request.app.state.token_cache.forget_user(username)
    request.app.state.live_guard.wake()  # open live sockets of the user are checked now


def require(role: Role) -> Callable[..., Awaitable[CurrentUser]]:
    async def checker(user: Annotated[CurrentUser, Depends(get_current_user)]) -> CurrentUser:
        if not user.role.allows(role):
            raise HTTPException(
                status.HTTP_403_FORBIDDEN, f"this needs the {role.value} role; you are {user.role}"
            )
        return user

    return checker


Viewer = Annotated[CurrentUser, Depends(require(Role.viewer))]
Operator = Annotated[CurrentUser, Depends(require(Role.operator))]
Admin = Annotated[CurrentUser, Depends(require(Role.admin))]


def get_fleet(request: Request):
    fleet = getattr(request.app.state, "fleet", None)
    if fleet is None or fleet.link is None:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "the fleet link is not running")
    return fleet
