"""Waiting missions of a fleet mission: dispatched when their start delay has passed.

A fleet plan may give a region's mower a start delay (:mod:`backend.planning.fleet_schedule`: the way
to keep it from meeting a neighbour on their shared margin). Its mission is created pending with the
time it is due (``fleet_mission_parts.dispatch_at``, in the database, so a restarted backend still sends
it), and this loop dispatches it when the delay has passed on the plan's clock: the clock of the mower
that set off first, as its telemetry gives it (``t``, the agent's own clock: the wall clock on a real
mower, the simulated one on a simulated mower, however fast that runs), since the first point of its
track; or at ``dispatch_at`` on the backend's clock (the delay in real seconds from the fleet mission's
creation) if that comes first. Either way it goes whatever the other mowers do (a paused mower's clock
runs on, a stopped one's clock stops and ``dispatch_at`` comes): a mower that stops never makes the
others wait forever, and the operator, who sees the waiting mission, may dispatch it sooner
(``POST .../dispatch?mower_id=``).
Each due mission is claimed by clearing its time in one compare-and-set, so two backends (or one
restarted) send it once.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from datetime import timedelta
from typing import Any, Protocol

from sqlalchemy import CursorResult, func, select, update
from sqlalchemy.orm import Session, sessionmaker

from backend import audit
from backend.db.models import FleetMissionPart, FleetMissionRecord, FleetPlanPart, MissionRecord, TrackPoint
from backend.db.types import utcnow
from backend.fleet.errors import FleetError
from protocol.messages import MissionState

log = logging.getLogger("mowfleet.fleet_starts")

CHECK_S = 0.25  # how often due missions are looked for
MIN_WAIT_S = 0.05


class Dispatches(Protocol):
    """What the loop asks of the fleet service."""

    async def dispatch(self, mission_id: int, user: str) -> None: ...
    def telemetry_of(self, mower_id: str) -> dict[str, Any] | None: ...


def wall_delay(delay_s: float) -> timedelta:
    """The backend's wait for a start delay of ``delay_s`` plan seconds: as many real seconds."""
    return timedelta(seconds=max(0.0, delay_s))


ClockOf = Callable[[str], float | None]  # a mower's own clock, from its latest telemetry


def _plan_seconds(db: Session, fleet_mission_id: int, clock_of: ClockOf) -> float | None:
    """Plan seconds since the fleet mission's first mower set off, on that mower's own clock."""
    first = db.scalars(
        select(MissionRecord)
        .join(FleetMissionPart, FleetMissionPart.mission_id == MissionRecord.id)
        .where(FleetMissionPart.fleet_mission_id == fleet_mission_id, MissionRecord.started_at.is_not(None))
        .order_by(MissionRecord.started_at)
        .limit(1)
    ).first()
    if first is None:
        return None
    began = db.scalar(select(func.min(TrackPoint.t)).where(TrackPoint.mission_id == first.id))
    now = clock_of(first.mower_id)
    if began is None or now is None or now < began:
        return None  # nothing stored yet, or the agent restarted with another clock
    return float(now - began)


def next_due_s(sf: sessionmaker[Session]) -> float | None:
    """Seconds until the next waiting mission is due (None: none waits)."""
    with sf() as db:
        at = db.scalar(select(func.min(FleetMissionPart.dispatch_at)))
        return None if at is None else (at - utcnow()).total_seconds()


def _claim_due(sf: sessionmaker[Session], clock_of: ClockOf) -> list[tuple[int, str]]:
    """(mission id, who created the fleet mission) of every waiting mission now due, each claimed."""
    with sf() as db:
        rows = db.execute(
            select(
                FleetMissionPart.id,
                FleetMissionPart.dispatch_at,
                FleetMissionPart.fleet_mission_id,
                FleetPlanPart.start_delay_s,
                MissionRecord.id,
                MissionRecord.state,
            )
            .join(MissionRecord, MissionRecord.id == FleetMissionPart.mission_id)
            .join(FleetMissionRecord, FleetMissionRecord.id == FleetMissionPart.fleet_mission_id)
            .join(
                FleetPlanPart,
                (FleetPlanPart.fleet_plan_id == FleetMissionRecord.fleet_plan_id)
                & (FleetPlanPart.position == FleetMissionPart.position),
            )
            .where(FleetMissionPart.dispatch_at.is_not(None))
        ).all()
        now = utcnow()
        due = []
        for part_id, at, fleet_mission_id, delay_s, mission_id, state in rows:
            if at is not None and at > now and state == MissionState.pending.value:
                elapsed = _plan_seconds(db, fleet_mission_id, clock_of)
                if elapsed is None or elapsed < delay_s:
                    continue
            claimed = db.execute(
                update(FleetMissionPart)
                .where(FleetMissionPart.id == part_id, FleetMissionPart.dispatch_at == at)
                .values(dispatch_at=None)
            )
            if not isinstance(claimed, CursorResult) or claimed.rowcount != 1:
                continue  # another backend took it
            if state != MissionState.pending.value:
                continue  # dispatched or aborted by hand meanwhile: nothing left to wait for
            record = db.scalar(
                select(FleetMissionRecord)
                .join(FleetMissionPart, FleetMissionPart.fleet_mission_id == FleetMissionRecord.id)
                .where(FleetMissionPart.id == part_id)
            )
            due.append((mission_id, record.created_by if record else "fleet"))
        db.commit()
        return due


def _record_failure(sf: sessionmaker[Session], mission_id: int, user: str, reason: str) -> None:
    with sf() as db:
        audit.record(db, user, "fleet_mission.delayed_dispatch", f"mission {mission_id}", "failed", reason)
        db.commit()


def _clock_of(fleet: Dispatches) -> ClockOf:
    def clock(mower_id: str) -> float | None:
        t = (fleet.telemetry_of(mower_id) or {}).get("t")
        return None if t is None else float(t)

    return clock


async def dispatch_due(sf: sessionmaker[Session], fleet: Dispatches) -> int:
    """Dispatches every waiting mission that is due; how many were tried."""
    due = await asyncio.to_thread(_claim_due, sf, _clock_of(fleet))
    for mission_id, user in due:
        try:
            await fleet.dispatch(mission_id, user)
        except FleetError as exc:  # the mission stays pending (or failed, refused): the operator sees it
            log.warning("delayed dispatch of mission %s: %s", mission_id, exc.message)
            await asyncio.to_thread(_record_failure, sf, mission_id, user, exc.message)
    return len(due)


async def delayed_starts_loop(sf: sessionmaker[Session], fleet: Dispatches, check_s: float = CHECK_S) -> None:
    """Runs until cancelled (the fleet service's background task)."""
    while True:
        wait = check_s
        try:
            await dispatch_due(sf, fleet)
            until = await asyncio.to_thread(next_due_s, sf)
            if until is not None:  # on the backend's clock: wake up then, not up to a check later
                wait = min(check_s, max(MIN_WAIT_S, until))
        except Exception:  # a database hiccup must not end the loop
            log.exception("delayed fleet starts")
        await asyncio.sleep(wait)
