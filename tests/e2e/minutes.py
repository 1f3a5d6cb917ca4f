"""A start time typed into a schedule in a browser test."""

from __future__ import annotations

import time
from datetime import UTC, datetime

DAYS = ("mon", "tue", "wed", "thu", "fri", "sat", "sun")


def this_minute_utc() -> datetime:
    """Now, not in the last seconds of a minute (a start time typed then could be passed when saved, and
    the schedule would wait a week)."""
    now = datetime.now(UTC)
    if now.second >= 50:
        time.sleep(61 - now.second)
        now = datetime.now(UTC)
    return now
