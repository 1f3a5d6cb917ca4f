"""What re-checking the tokens of open live sockets costs: one round of the guard's database check
(`backend.api.live_auth.read_token_state`) for N open sockets of U users, on SQLite and PostgreSQL.

    .venv/bin/python bench/bench_live_guard.py [--sockets 10,100,1000,5000] [--users 50] [--rounds 30]
                                               [--database URL]

The guard makes one such round a second for all open sockets of a process; a row prints the median and
p95 time of a round. Without --database it runs on a temporary SQLite file; a PostgreSQL URL gets a
database of its own on that server, dropped afterwards.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import uuid
from datetime import UTC, datetime, timedelta

from sqlalchemy import create_engine, text
from sqlalchemy.orm import sessionmaker

from backend.api.live_auth import read_token_state
from backend.db.migrate import upgrade
from backend.db.models import RevokedToken, User


def run(url: str, sockets: list[int], users: int, rounds: int) -> None:
    upgrade(url)
    engine = create_engine(url)
    factory = sessionmaker(engine)
    with factory() as db:
        rows = [User(username=f"u{i}", password_hash="x", role="viewer") for i in range(users)]
        db.add_all(rows)
        db.commit()
        uids = [u.uid for u in rows]
        # a revoked-token table of realistic size: a day of logouts
        soon = datetime.now(UTC) + timedelta(hours=12)
        db.add_all(RevokedToken(jti=uuid.uuid4().hex, expires_at=soon) for _ in range(2000))
        db.commit()
    print(f"{'database':<12} {'sockets':>8} {'users':>6} {'round p50 (ms)':>15} {'round p95 (ms)':>15}")
    for n in sockets:
        subjects = {uids[i % users] for i in range(n)}
        jtis = {uuid.uuid4().hex for _ in range(n)}
        times = []
        for _ in range(rounds):
            t0 = time.perf_counter()
            with factory() as db:
                found, revoked = read_token_state(db, subjects, jtis)
            times.append((time.perf_counter() - t0) * 1000)
            assert len(found) == len(subjects) and not revoked
        times.sort()
        p95 = times[min(len(times) - 1, int(0.95 * len(times)))]
        p50 = statistics.median(times)
        print(f"{engine.dialect.name:<12} {n:>8} {len(subjects):>6} {p50:>15.2f} {p95:>15.2f}")
    engine.dispose()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sockets", default="10,100,1000,5000")
    ap.add_argument("--users", type=int, default=50)
    ap.add_argument("--rounds", type=int, default=30)
    ap.add_argument("--database", default="")
    args = ap.parse_args()
    sockets = [int(s) for s in args.sockets.split(",")]
    if not args.database:
        with tempfile.TemporaryDirectory() as d:
            run(f"sqlite:///{d}/guard.db", sockets, args.users, args.rounds)
        return 0
    name = f"mowfleet_bench_{uuid.uuid4().hex[:8]}"
    admin = create_engine(args.database, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        run(args.database.rsplit("/", 1)[0] + f"/{name}", sockets, args.users, args.rounds)
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()
    return 0


if __name__ == "__main__":
    sys.exit(main())
