"""The login limiter: refused logins in a sliding minute, counted in the database.

At most ``per_minute`` refusals per (username, client) and ``per_client`` per client, whatever the name.
Only failures count, so a user who logs in often is never held back, and a name is limited per client:
someone guessing `admin`'s password from one address does not lock `admin` out elsewhere.

The refusals are rows of ``login_failures``, not a replica's memory: behind a reverse proxy that spreads
the attempts over several backend replicas, one client still gets ``per_minute`` guesses in all, not
``per_minute`` on each replica, and a restarted backend does not forget them. Which address is the client
is decided by uvicorn (the connection's own, or a configured proxy's X-Forwarded-For: ``forwarded_allow_ips``
in backend/config.py).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from backend.db.models import LoginFailure

WINDOW_S = 60.0
_FIELD_LEN = 64  # the columns' length: longer names and addresses are counted by their first 64 characters


class LoginRateLimiter:
    def __init__(
        self, per_minute: int, per_client: int | None = None, clock: Callable[[], float] = time.time
    ) -> None:
        self.per_minute = per_minute
        self.per_client = per_client if per_client is not None else 5 * per_minute
        self.clock = clock

    def allow(self, db: Session, username: str, client: str) -> bool:
        """Whether a login attempt of `username` from `client` may be checked now."""
        since = self.clock() - WINDOW_S
        username, client = username[:_FIELD_LEN], client[:_FIELD_LEN]
        recent = (
            select(func.count())
            .select_from(LoginFailure)
            .where(LoginFailure.client == client, LoginFailure.at > since)
        )
        if (db.scalar(recent) or 0) >= self.per_client:
            return False
        named = recent.where(LoginFailure.username == username)
        return (db.scalar(named) or 0) < self.per_minute

    def failed(self, db: Session, username: str, client: str) -> None:
        """Counts a refused attempt (written with the caller's commit) and drops what has left the window."""
        now = self.clock()
        db.execute(delete(LoginFailure).where(LoginFailure.at <= now - WINDOW_S))
        db.add(LoginFailure(username=username[:_FIELD_LEN], client=client[:_FIELD_LEN], at=now))
