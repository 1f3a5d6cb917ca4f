"""Mower ownership among backend replicas: a lease per mower in PostgreSQL, with an expiry.

Every replica hears every mower (for its live feed), but only the mower's owner stores its telemetry, asks
it for what is missing, applies its events and sends it missions and commands. Ownership is a row of
``mower_leases`` (mower, owner, expires_at, epoch); each replica renews all of its rows in one statement
every ``renew_s``, each for ``ttl_s``. A replica that dies stops renewing: its rows expire and the others
take the mowers over at their next tick (within ``ttl_s + renew_s``). Times are the database's clock
(``extract(epoch from clock_timestamp())``), so the replicas' clocks never need to agree. A replica
counts its own leases valid only until ``ttl_s`` after it *sent* its last successful renewal (its
monotonic clock): cut off from the database, it stops acting as owner before anyone can take over.

Replicas share the fleet: each renews a row in ``backend_replicas`` too, and claims mowers only up to its
share (ceil(mowers / live replicas)); one holding more than its share hands the surplus back, which
another claims. Which mowers a replica prefers is rendezvous hashing of (replica, mower), so the replicas
reach for different mowers rather than race for the same ones.

See docs/ARCHITECTURE.md ("Scaling out") for why leases with an expiry and not advisory locks.
"""

from __future__ import annotations

import logging
import math
import time
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field

from sqlalchemy import text
from sqlalchemy.orm import Session, sessionmaker

log = logging.getLogger("mowfleet.lease")

_NOW = "extract(epoch from clock_timestamp())"
_REPLICA = text(
    "INSERT INTO backend_replicas (id, started_at, expires_at) "
    f"VALUES (:me, {_NOW}, {_NOW} + :ttl) "
    "ON CONFLICT (id) DO UPDATE SET expires_at = excluded.expires_at"
)
_LIVE_REPLICAS = text(f"SELECT id FROM backend_replicas WHERE expires_at > {_NOW}")
_RENEW = text(f"UPDATE mower_leases SET expires_at = {_NOW} + :ttl WHERE owner = :me RETURNING mower_id")
_TAKEN = text(f"SELECT mower_id FROM mower_leases WHERE owner <> :me AND expires_at > {_NOW}")
# many mowers in one statement each: a tick costs a handful of round trips whatever the fleet's size
_CLAIM = text(
    "INSERT INTO mower_leases (mower_id, owner, expires_at, epoch) "
    f"SELECT m, :me, {_NOW} + :ttl, 1 FROM unnest(CAST(:mowers AS text[])) AS m "
    "ON CONFLICT (mower_id) DO UPDATE SET owner = excluded.owner, expires_at = excluded.expires_at, "
    "epoch = mower_leases.epoch + 1 "
    f"WHERE mower_leases.expires_at < {_NOW} OR mower_leases.owner = excluded.owner "
    "RETURNING mower_id"
)
_RELEASE = text("DELETE FROM mower_leases WHERE owner = :me AND mower_id = ANY(CAST(:mowers AS text[]))")
_RELEASE_ALL = text("DELETE FROM mower_leases WHERE owner = :me")
_FORGET_REPLICA = text("DELETE FROM backend_replicas WHERE id = :me")
_OWNER = text(f"SELECT owner FROM mower_leases WHERE mower_id = :mower AND expires_at > {_NOW}")
_PURGE_REPLICAS = text(f"DELETE FROM backend_replicas WHERE expires_at < {_NOW} - 3600")


def preference(replica_id: str, mower_id: str) -> int:
    """Rendezvous hashing: the replica with the highest score for a mower is the one that reaches for it."""
    return zlib.crc32(f"{replica_id}/{mower_id}".encode())


@dataclass
class Change:
    gained: set[str] = field(default_factory=set)
    lost: set[str] = field(default_factory=set)


class LeaseManager:
    """One replica's leases. `tick` runs on a worker thread; `owned` is read on the event loop."""

    def __init__(
        self, replica_id: str, session_factory: sessionmaker[Session], ttl_s: float, renew_s: float
    ) -> None:
        if not replica_id:
            raise ValueError("a replica needs an id")
        if not 0 < renew_s < ttl_s:
            raise ValueError(f"the lease renewal ({renew_s:g} s) must come well within its ttl ({ttl_s:g} s)")
        self.replica_id = replica_id
        self.sf = session_factory
        self.ttl_s = ttl_s
        self.renew_s = renew_s
        self._owned: frozenset[str] = frozenset()
        self._valid_until = -math.inf  # time.monotonic() after which our leases may be someone else's
        self.replicas: list[str] = [replica_id]
        self._ticks = 0

    # -- reads (the event loop) ----------------------------------------------------------------------------
    def owned(self) -> frozenset[str]:
        """The mowers this replica owns now (none once its leases may have expired)."""
        return self._owned if time.monotonic() < self._valid_until else frozenset()

    def owns(self, mower_id: str) -> bool:
        return mower_id in self.owned()

    def owner_of(self, mower_id: str) -> str | None:
        """The replica that owns a mower by the database now (None: nobody; it is changing hands)."""
        if self.owns(mower_id):
            return self.replica_id
        with self.sf() as db:
            return db.execute(_OWNER, {"mower": mower_id}).scalar()

    # -- the tick (a worker thread) ------------------------------------------------------------------------
    def tick(self, candidates: Iterable[str]) -> Change:
        """Renews this replica's leases, claims mowers up to its share and hands back a surplus, in one
        transaction. Returns the mowers gained and lost since the last tick. A database error loses
        nothing here: the leases simply run out at their expiry, and `owned` says so."""
        me, ttl = self.replica_id, self.ttl_s
        before = self.owned()
        sent = time.monotonic()
        try:
            with self.sf() as db:
                db.execute(_REPLICA, {"me": me, "ttl": ttl})
                self._ticks += 1
                if self._ticks % 1000 == 1:
                    db.execute(_PURGE_REPLICAS)
                replicas = sorted(db.execute(_LIVE_REPLICAS).scalars())
                mine = set(db.execute(_RENEW, {"me": me, "ttl": ttl}).scalars())
                known = set(candidates)
                share = math.ceil(len(known) / max(1, len(replicas)))
                if len(mine) < share:
                    taken = set(db.execute(_TAKEN, {"me": me}).scalars())
                    free = sorted(known - taken - mine, key=lambda m: -preference(me, m))
                    claim = sorted(free[: share - len(mine)])  # in key order: no two ticks deadlock
                    if claim:
                        mine |= set(db.execute(_CLAIM, {"mowers": claim, "me": me, "ttl": ttl}).scalars())
                elif len(mine) > share:
                    # hand back first what another replica prefers most
                    others = [r for r in replicas if r != me]
                    ranked = sorted(mine, key=lambda m: max((preference(r, m) for r in others), default=0))
                    surplus = sorted(ranked[share:])
                    db.execute(_RELEASE, {"mowers": surplus, "me": me})
                    mine -= set(surplus)
                db.commit()
        except Exception as exc:
            log.warning("lease renewal failed (the leases run out at their expiry): %s", exc)
            return Change(set(), set(before - self.owned()))
        self.replicas = replicas
        self._owned = frozenset(mine)
        self._valid_until = sent + ttl
        return Change(set(mine - before), set(before - mine))

    def release_all(self) -> None:
        """At a clean stop: every lease handed back at once, so the others take over without waiting."""
        self._owned, self._valid_until = frozenset(), -math.inf
        try:
            with self.sf() as db:
                db.execute(_RELEASE_ALL, {"me": self.replica_id})
                db.execute(_FORGET_REPLICA, {"me": self.replica_id})
                db.commit()
        except Exception as exc:
            log.warning("could not hand the leases back (they run out at their expiry): %s", exc)
