"""Track points written once: a sample already stored (a replay of what an earlier owner of the mower
wrote, a batch written again after a failover) is skipped, never stored twice or refused with the batch.

The fast path stays PostgreSQL's COPY, inside a savepoint; only a batch that meets a row already stored
goes again as INSERT ... ON CONFLICT DO NOTHING on the unique (mower_id, boot, seq).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import psycopg


def copy_once(
    raw: psycopg.Connection[Any], copy: Callable[[], None], columns: Sequence[str], rows: list[tuple]
) -> None:
    """Runs `copy` (a COPY of `rows` into track_points on `raw`) in a savepoint; if a row is there already,
    rolls the COPY back and inserts the rows that are not."""
    with raw.cursor() as cur:
        cur.execute("SAVEPOINT track_copy")
        try:
            copy()
        except psycopg.errors.UniqueViolation:
            cur.execute("ROLLBACK TO SAVEPOINT track_copy")
            marks = ", ".join(["%s"] * len(columns))
            cur.executemany(
                f"INSERT INTO track_points ({', '.join(columns)}) VALUES ({marks}) "
                "ON CONFLICT (mower_id, boot, seq) DO NOTHING",
                rows,
            )
        else:
            cur.execute("RELEASE SAVEPOINT track_copy")
