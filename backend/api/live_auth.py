"""Authentication of the live WebSocket: where its token comes from, and why an open socket is closed.

The token comes in the ``Sec-WebSocket-Protocol`` header as ``bearer.<token>`` (what the UI sends, next to
the protocol name ``mowfleet.v1`` that the server answers with), or as ``?token=`` for scripts. Query
strings get logged; headers do not.

A socket outlives the request that checked its token, so every open socket is checked again: the
`LiveGuard` asks the database once a second, in one statement for all open sockets, whether their users
still exist with the same role and token generation and whether their tokens were revoked, and closes
the socket of any that fails with code 4401 (the UI then logs out). A revocation made in this process
wakes the guard at once; one made by another process on the same database is seen at the next check.
A token's expiry needs no database: the socket is closed when it passes.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from fastapi import WebSocket
from sqlalchemy import Integer, String, literal, select, union_all
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session

from backend.auth import Role, TokenClaims
from backend.db.models import RevokedToken, User

log = logging.getLogger("mowfleet.live")

PROTOCOL = "mowfleet.v1"
TOKEN_PROTOCOL_PREFIX = "bearer."
CLOSE_UNAUTHORIZED = 4401
CHECK_INTERVAL_S = 1.0
CHUNK = 500  # ids per IN list: a few statements for a crowd of sockets, each a bounded size


def offered_protocols(ws: WebSocket) -> list[str]:
    header = ws.headers.get("sec-websocket-protocol", "")
    return [p.strip() for p in header.split(",") if p.strip()]


def token_of(ws: WebSocket) -> str | None:
    """The bearer token of a live socket: from its subprotocols, else from ``?token=``."""
    for p in offered_protocols(ws):
        if p.startswith(TOKEN_PROTOCOL_PREFIX):
            return p.removeprefix(TOKEN_PROTOCOL_PREFIX)
    return ws.query_params.get("token")


def accepted_protocol(ws: WebSocket) -> str | None:
    """The subprotocol to answer with: ours if offered (a browser that offered some needs one back);
    never the token."""
    return PROTOCOL if PROTOCOL in offered_protocols(ws) else None


@dataclass(eq=False)
class Watched:
    """An open socket's token and what it was accepted as."""

    claims: TokenClaims
    role: Role
    ended: asyncio.Event = field(default_factory=asyncio.Event)
    reason: str = ""

    def end(self, reason: str) -> None:
        if not self.ended.is_set():
            self.reason = reason
            self.ended.set()


Check = Callable[[Session, set[str], set[str]], tuple[dict[str, tuple[str, int]], set[str]]]


def read_token_state(
    db: Session, subjects: set[str], jtis: set[str]
) -> tuple[dict[str, tuple[str, int]], set[str]]:
    """For these users (by uid) their (role, token generation), and which of these tokens are revoked."""
    users: dict[str, tuple[str, int]] = {}
    revoked: set[str] = set()
    subj, jti = sorted(subjects), sorted(jtis)
    for i in range(0, max(len(subj), len(jti)), CHUNK):
        parts = []
        if s := subj[i : i + CHUNK]:
            parts.append(
                select(literal("u").label("kind"), User.uid, User.role, User.token_generation).where(
                    User.uid.in_(s)
                )
            )
        if j := jti[i : i + CHUNK]:
            parts.append(
                select(
                    literal("r"),
                    RevokedToken.jti,
                    literal("", String()),
                    literal(0, Integer()),
                ).where(RevokedToken.jti.in_(j))
            )
        stmt = union_all(*parts) if len(parts) > 1 else parts[0]
        for kind, key, role, gen in db.execute(stmt):
            if kind == "u":
                users[key] = (role, gen)
            else:
                revoked.add(key)
    return users, revoked


def verdict(w: Watched, users: dict[str, tuple[str, int]], revoked: set[str], now: float) -> str | None:
    """Why this socket must close, or None."""
    if w.claims.expires_at.timestamp() <= now:
        return "token has expired; log in again"
    row = users.get(w.claims.subject)
    if row is None:
        return "the user of this token no longer exists"
    role, generation = row
    if generation != w.claims.generation or w.claims.jti in revoked:
        return "token has been revoked; log in again"
    if role != w.role.value:
        return "your role has changed; log in again"
    return None


class LiveGuard:
    """Closes open live sockets whose tokens are no longer good (see the module's docstring)."""

    def __init__(
        self,
        session_factory: Callable[[], Session],
        slots: asyncio.Semaphore | None = None,
        interval_s: float = CHECK_INTERVAL_S,
        check: Check = read_token_state,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.session_factory = session_factory
        self.clock = clock  # the wall clock (seconds since the epoch) that token expiries are read against
        self.slots = slots
        self.interval_s = interval_s
        self.check = check
        self.checks = 0  # database checks made (each one statement per CHUNK sockets)
        self._open: set[Watched] = set()
        self._task: asyncio.Task | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._wake: asyncio.Event | None = None

    def watch(self, claims: TokenClaims, role: Role) -> Watched:
        """Called on the event loop when a socket is accepted."""
        w = Watched(claims, role)
        self._open.add(w)
        if self._task is None or self._task.done():
            self._loop = asyncio.get_running_loop()
            self._wake = asyncio.Event()
            self._task = asyncio.create_task(self._run(), name="live-guard")
        return w

    def unwatch(self, w: Watched) -> None:
        self._open.discard(w)

    def wake(self) -> None:
        """Check now (from any thread): a token was just revoked in this process."""
        loop, wake = self._loop, self._wake
        if loop is not None and wake is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(wake.set)

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    async def _run(self) -> None:
        assert self._wake is not None
        while self._open:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), self.interval_s)
            self._wake.clear()
            await self.check_now()

    async def check_now(self) -> None:
        sockets = [w for w in self._open if not w.ended.is_set()]
        if not sockets:
            return
        subjects = {w.claims.subject for w in sockets}
        jtis = {w.claims.jti for w in sockets}

        def read() -> tuple[dict[str, tuple[str, int]], set[str]]:
            with self.session_factory() as db:
                return self.check(db, subjects, jtis)

        try:
            if self.slots is None:
                users, revoked = await asyncio.to_thread(read)
            else:
                async with self.slots:
                    users, revoked = await asyncio.to_thread(read)
        except SQLAlchemyError as exc:
            # cannot tell: keep the sockets and ask again (expiry is still enforced below)
            log.warning("live: cannot check the tokens of open sockets (%s)", type(exc).__name__)
            users, revoked = None, set()
        self.checks += 1
        now = self.clock()
        for w in sockets:
            if users is None:
                if w.claims.expires_at.timestamp() <= now:
                    w.end("token has expired; log in again")
                continue
            if (reason := verdict(w, users, revoked, now)) is not None:
                w.end(reason)


async def close_when_ended(ws: WebSocket, w: Watched) -> None:
    """A task beside the socket's own: closes it with 4401 once the guard says its token is no good."""
    await w.ended.wait()
    with contextlib.suppress(Exception):
        await ws.close(code=CLOSE_UNAUTHORIZED, reason=w.reason[:120])
