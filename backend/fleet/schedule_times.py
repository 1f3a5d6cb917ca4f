"""When a schedule's occurrences fall: local days and start times in the schedule's time zone, in UTC.

An occurrence is the day's start time; it may start from then until its deadline: the window's
"not after" time that day, or the end of that local day when the window has no end. Occurrences before
the schedule was last saved do not count (saving at 15:00 a schedule that starts at 07:00 does not start
it at once).
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, date, datetime, time, timedelta
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

DAYS = ("mon", "tue", "wed", "thu", "fri", "sat", "sun")


def hhmm(text: str) -> time:
    hours, minutes = text.split(":")
    return time(int(hours), int(minutes))


def zone(name: str) -> ZoneInfo:
    """The time zone named, or ValueError saying it is unknown."""
    try:
        return ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError) as exc:
        raise ValueError(f"unknown time zone {name!r} (use an IANA name such as Europe/Zurich)") from exc


@dataclass(frozen=True)
class Timing:
    """What of a schedule decides when it runs."""

    days: tuple[str, ...]
    start_time: str
    not_before: str | None
    not_after: str | None
    timezone: str
    since: datetime  # occurrences before this (UTC) do not count

    @classmethod
    def of(cls, record) -> Timing:
        return cls(
            tuple(record.days),
            record.start_time,
            record.not_before,
            record.not_after,
            record.timezone,
            record.updated_at or record.created_at,
        )


@dataclass(frozen=True)
class Occurrence:
    at: datetime  # UTC
    deadline: datetime  # UTC: the last moment it may still start
    not_after: str | None  # the window's end, local, as given


def _local(day: date, t: time, tz: ZoneInfo) -> datetime:
    return datetime.combine(day, t, tzinfo=tz).astimezone(UTC)


def occurrence_on(timing: Timing, day: date) -> Occurrence | None:
    """The occurrence on local date `day`, if the schedule runs that weekday."""
    if DAYS[day.weekday()] not in timing.days:
        return None
    tz = zone(timing.timezone)
    start = hhmm(timing.start_time)
    if timing.not_before is not None:
        start = max(start, hhmm(timing.not_before))
    at = _local(day, start, tz)
    if timing.not_after is not None:
        deadline = _local(day, hhmm(timing.not_after), tz)
    else:
        deadline = _local(day + timedelta(days=1), time(0, 0), tz)
    return Occurrence(at, deadline, timing.not_after)


def _counts(timing: Timing, occ: Occurrence) -> bool:
    return occ.at >= timing.since.replace(second=0, microsecond=0)


def due(timing: Timing, now: datetime) -> Occurrence | None:
    """The occurrence that may start at `now` (UTC): its start time passed, its deadline not yet."""
    today = now.astimezone(zone(timing.timezone)).date()
    occ = occurrence_on(timing, today)
    if occ is None or not _counts(timing, occ) or not occ.at <= now < occ.deadline:
        return None
    return occ


def next_start(timing: Timing, now: datetime) -> datetime | None:
    """The next occurrence's start time after `now` (UTC), within the coming eight days."""
    today = now.astimezone(zone(timing.timezone)).date()
    for k in range(9):
        occ = occurrence_on(timing, today + timedelta(days=k))
        if occ is not None and occ.at > now and _counts(timing, occ):
            return occ.at
    return None
