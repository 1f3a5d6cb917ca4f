"""Waiting missions of a fleet mission: dispatched when their start delay has passed.

A fleet plan may give a region's mower a start delay (:mod:`backend.planning.fleet_schedule`: the way
to keep it from meeting a neighbour on their shared margin). Its mission is created pending with the
time it is due (``fleet_mission_parts.dispatch_at``, in the database, so a restarted backend still sends
it), and this loop dispatches it when the delay has passed on the plan's clock: when the mower that
set off first is as far through its plan as the schedule has it then (its progress times its plan's
time: a mower slower than forecast, a simulated one on a loaded machine, holds the next one back as
long); or at ``dispatch_at`` on the backend's clock (twice the delay, in real seconds, after the fleet
mission was created) if that comes first. So a mower that stops never makes the others wait forever,
and the operator, who sees the waiting mission, may dispatch it sooner (``POST .../dispatch?mower_id=``).
Each due mission is claimed by clearing its time in one compare-and-set, so two backends (or one
restarted) send it once.
"""

from __future__ import annotations

import asyncio
import logging
from datetime import timedelta
from typing import Protocol

from sqlalchemy import CursorResult, func, select, update
from sqlalchemy.orm import Session, sessionmaker

from backend import audit
from backend.db.models import FleetMissionPart, FleetMissionRecord, FleetPlanPart, MissionRecord, PlanRecord
from backend.db.types import utcnow
from backend.fleet.errors import FleetError
from protocol.messages import MissionState

log = logging.getLogger("mowfleet.fleet_starts")

CHECK_S = 0.25  # how often due missions are looked for while some wait
IDLE_CHECK_S = 1.0  # how often the loop looks whether any waits at all (one small query)
MIN_WAIT_S = 0.05
FALLBACK_FACTOR = 2.0  # the backend's clock sends a waiting mission after this many times its delay


class Dispatches(Protocol):
    """What the loop asks of the fleet service."""

    async def dispatch(self, mission_id: int, user: str) -> None: ...


def wall_delay(delay_s: float) -> timedelta:
    """The longest the backend waits for a start delay of ``delay_s`` plan seconds: twice as many real
    seconds (the first mower may be slower than its plan, but a stopped one must not hold the rest)."""
    return timedelta(seconds=FALLBACK_FACTOR * max(0.0, delay_s))


def _plan_seconds(db: Session, fleet_mission_id: int) -> float | None:
    """How far (plan seconds) the fleet mission's first mower has come: its progress times its plan's
    time (once done, plus the real seconds since)."""
    first = db.scalars(
        select(MissionRecord)
        .join(FleetMissionPart, FleetMissionPart.mission_id == MissionRecord.id)
        .where(FleetMissionPart.fleet_mission_id == fleet_mission_id, MissionRecord.started_at.is_not(None))
        .order_by(MissionRecord.started_at)
        .limit(1)
    ).first()
    if first is None:
        return None
    plan = db.get_one(PlanRecord, first.plan_id)
    planned = float((plan.stats or {}).get("est_duration_s") or 0.0)
    done = planned * min(1.0, max(0.0, float(first.progress or 0.0)))
    if first.state == MissionState.completed.value and first.ended_at is not None:
        done = planned + (utcnow() - first.ended_at).total_seconds()
    return done


def next_due_s(sf: sessionmaker[Session]) -> float | None:
    """Seconds until the next waiting mission is due on the backend's clock (None: none waits)."""
    with sf() as db:
        at = db.scalar(select(func.min(FleetMissionPart.dispatch_at)))
        return None if at is None else (at - utcnow()).total_seconds()


def _claim_due(sf: sessionmaker[Session]) -> list[tuple[int, str]]:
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
                elapsed = _plan_seconds(db, fleet_mission_id)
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


async def dispatch_due(sf: sessionmaker[Session], fleet: Dispatches) -> int:
    """Dispatches every waiting mission that is due; how many were tried."""
    due = await asyncio.to_thread(_claim_due, sf)
    for mission_id, user in due:
        try:
            await fleet.dispatch(mission_id, user)
        except FleetError as exc:  # the mission stays pending (or failed, refused): the operator sees it
            log.warning("delayed dispatch of mission %s: %s", mission_id, exc.message)
            await asyncio.to_thread(_record_failure, sf, mission_id, user, exc.message)
    return len(due)


async def delayed_starts_loop(
    sf: sessionmaker[Session], fleet: Dispatches, check_s: float = CHECK_S, idle_s: float = IDLE_CHECK_S
) -> None:
    """Runs until cancelled (the fleet service's background task). While no mission waits it looks once
    every ``idle_s`` (a start delay is never shorter than that matters: tens of seconds), so an idle
    backend does not spend its event loop and database on the joins of `_claim_due` four times a
    second."""
    while True:
        wait = idle_s
        try:
            until = await asyncio.to_thread(next_due_s, sf)
            if until is not None:
                await dispatch_due(sf, fleet)
                until = await asyncio.to_thread(next_due_s, sf)
            if until is not None:  # on the backend's clock: wake up then, not up to a check later
                wait = min(check_s, max(MIN_WAIT_S, until))
        except Exception:  # a database hiccup must not end the loop
            log.exception("delayed fleet starts")
        await asyncio.sleep(wait)
