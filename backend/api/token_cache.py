"""Tokens already checked against the database, kept for a few seconds.

Every request shows its token, and the map polls about once a second, so most requests would ask the
database the same question as their predecessor: does this user still exist and is this token still good?
An answer is kept for TTL_S. Whatever revokes a token in this process (logout, revoke-tokens, deleting the
user) forgets the user's answers at once; a per-user epoch keeps a check that read the database before
the revocation from storing its stale answer after it. Another process serving the same database would
notice a revocation made here within TTL_S.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar


class _HasUsername(Protocol):
    @property
    def username(self) -> str: ...


U = TypeVar("U", bound=_HasUsername)  # the checked user (``backend.api.deps.CurrentUser``)

TTL_S = 5.0
MAX_ENTRIES = 10_000


@dataclass(frozen=True)
class _Entry(Generic[U]):
    user: U
    until: float  # the cache's clock (time.monotonic()) after which the answer is asked for again
    expires: float  # time.time() when the token itself expires


class TokenCache(Generic[U]):
    def __init__(
        self,
        ttl_s: float = TTL_S,
        max_entries: int = MAX_ENTRIES,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.ttl_s = ttl_s
        self.clock = clock  # what an answer's ttl_s is counted on (monotonic seconds)
        self.max_entries = max_entries
        self._entries: dict[str, _Entry[U]] = {}
        self._epochs: dict[str, int] = {}
        self._lock = threading.Lock()

    def get(self, token: str) -> U | None:
        e = self._entries.get(token)
        if e is None:
            return None
        if self.clock() >= e.until or time.time() >= e.expires:
            self._entries.pop(token, None)
            return None
        return e.user

    def epoch(self, username: str) -> int:
        return self._epochs.get(username, 0)

    def put(self, token: str, user: U, expires: float, epoch: int) -> None:
        """Keeps the answer unless the user's tokens were revoked since `epoch` was read."""
        with self._lock:
            if self._epochs.get(user.username, 0) != epoch:
                return
            if len(self._entries) >= self.max_entries:
                self._entries.clear()  # a flood of distinct tokens: start over rather than grow
            self._entries[token] = _Entry(user, self.clock() + self.ttl_s, expires)

    def forget_user(self, username: str) -> None:
        with self._lock:
            self._epochs[username] = self._epochs.get(username, 0) + 1
            for token in [t for t, e in self._entries.items() if e.user.username == username]:
                del self._entries[token]
