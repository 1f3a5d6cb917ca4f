"""Shared dependencies: the database session, the current user and role checks."""

from __future__ import annotations

from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from typing import Annotated, TypeVar

import anyio.to_thread
from fastapi import Depends, HTTPException, Request, status
from fastapi.security import OAuth2PasswordBearer
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from backend.api.token_cache import TokenCache
from backend.auth import Role, TokenClaims, TokenError, decode_token
from backend.db.models import RevokedToken, User

TOKEN_URL = "/api/v1/auth/token"
oauth2_scheme = OAuth2PasswordBearer(tokenUrl=TOKEN_URL, auto_error=False)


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
        db = _session_factory(request)()
        try:
            yield db
        finally:
            db.close()


DB = Annotated[Session, Depends(get_db)]

T = TypeVar("T")


def _session_factory(request: Request) -> sessionmaker[Session]:
    state = request.app.state
    return state.read_session_factory if request.method in READS else state.session_factory


def _in_session(factory: sessionmaker[Session], work: Callable[[Session], T]) -> T:
    with factory() as db:
        return work(db)


async def in_session(request: Request, work: Callable[[Session], T]) -> T:
    """`work(db)` on a worker thread with a session of its own, opened and closed there: the whole of a
    request's database work in one hop off the event loop.

    The cheaper way for an ``async def`` endpoint than the ``DB`` dependency, with which a sync endpoint
    pays for a hop to run, another to check its answer, and its session's close on the event loop. Like
    ``DB``, it waits for a connection slot on the event loop first (see :func:`get_db`).
    """
    async with request.app.state.db_slots:
        return await anyio.to_thread.run_sync(_in_session, _session_factory(request), work)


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


def _look_up(factory: sessionmaker[Session], claims: TokenClaims) -> CurrentUser:
    with factory() as db:
        return user_of(db, claims)


async def get_current_user(
    request: Request, token: Annotated[str | None, Depends(oauth2_scheme)]
) -> CurrentUser:
    """The token's user (see :func:`current_user`)."""
    return await current_user(request, token)


async def current_user(request: Request, token: str | None) -> CurrentUser:
    """The token's user: from the token cache when it was checked moments ago, else from the database.

    A check the cache cannot answer reads through a session of its own, opened and closed on one worker
    thread, and takes no connection slot: it never holds a connection while it waits for anything else,
    and there are at most as many at once as worker threads, so the slots (and the pool's connections)
    are never all taken by requests waiting for each other. A request that is refused never waits for a
    slot."""
    cache: TokenCache[CurrentUser] = request.app.state.token_cache
    if token and (user := cache.get(token)) is not None:
        return user
    claims = token_claims(request.app.state.secret_key, token)
    epoch = cache.epoch(claims.username)
    user = await anyio.to_thread.run_sync(_look_up, request.app.state.read_session_factory, claims)
    if token:  # always: token_claims refused a missing one
        cache.put(token, user, claims.expires_at.timestamp(), epoch)
    return user


def forget_tokens(request: Request, username: str) -> None:
    """After a commit that revokes tokens of `username`: no cached answer about them is used again."""
    request.app.state.token_cache.forget_user(username)
    request.app.state.live_guard.wake()  # open live sockets of the user are checked now


class RoleBearer(OAuth2PasswordBearer):
    """The bearer token's user, when their role allows `role` (else 401 or 403).

    One dependency where a role check over :func:`get_current_user` over :data:`oauth2_scheme` would be
    three, each solved by FastAPI on every request; to OpenAPI it is the same OAuth2 password scheme.
    """

    def __init__(self, role: Role) -> None:
        super().__init__(tokenUrl=TOKEN_URL, scheme_name=oauth2_scheme.scheme_name, auto_error=False)
        self.role = role

    async def __call__(self, request: Request) -> CurrentUser:  # type: ignore[override]
        user = await current_user(request, await super().__call__(request))
        if not user.role.allows(self.role):
            raise HTTPException(
                status.HTTP_403_FORBIDDEN, f"this needs the {self.role.value} role; you are {user.role}"
            )
        return user


def require(role: Role) -> Callable[..., Awaitable[CurrentUser]]:
    return RoleBearer(role)


Viewer = Annotated[CurrentUser, Depends(require(Role.viewer))]
Operator = Annotated[CurrentUser, Depends(require(Role.operator))]
Admin = Annotated[CurrentUser, Depends(require(Role.admin))]


async def get_fleet(request: Request):
    # async: FastAPI runs a plain def dependency on a worker thread, a hop that costs more than this does
    fleet = getattr(request.app.state, "fleet", None)
    if fleet is None or fleet.link is None:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "the fleet link is not running")
    return fleet
