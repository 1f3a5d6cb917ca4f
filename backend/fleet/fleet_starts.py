"""Waiting missions of a fleet mission: dispatched when their start delay has passed.

A fleet plan may give a region's mower a start delay (:mod:`backend.planning.fleet_schedule`: the way
to keep it from meeting a neighbour on their shared margin). Its mission is created pending with the
time it is due (``fleet_mission_parts.dispatch_at``, in the database, so a restarted backend still sends
it), and this loop dispatches it then. The delay counts on the plan's clock from the fleet mission's
start, whatever the other mowers do: a mower that stops never makes the others wait forever, and the
operator, who sees the waiting mission, may dispatch it sooner (``POST .../dispatch?mower_id=``).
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
from backend.db.models import FleetMissionPart, FleetMissionRecord, MissionRecord
from backend.db.types import utcnow
from backend.fleet.errors import FleetError
from protocol.messages import MissionState

log = logging.getLogger("mowfleet.fleet_starts")

CHECK_S = 1.0  # how often due missions are looked for (sooner when one is due sooner)
MIN_WAIT_S = 0.05


class Dispatches(Protocol):
    async def dispatch(self, mission_id: int, user: str) -> None: ...


def wall_delay(delay_s: float, time_scale: float) -> timedelta:
    """The wall-clock wait for a start delay of ``delay_s`` plan seconds (simulated mowers run
    ``time_scale`` times faster than real time, so their plan seconds pass that much sooner)."""
    return timedelta(seconds=max(0.0, delay_s) / max(time_scale, 1e-9))


def next_due_s(sf: sessionmaker[Session]) -> float | None:
    """Seconds until the next waiting mission is due (None: none waits)."""
    with sf() as db:
        at = db.scalar(select(func.min(FleetMissionPart.dispatch_at)))
        return None if at is None else (at - utcnow()).total_seconds()


def _claim_due(sf: sessionmaker[Session]) -> list[tuple[int, str]]:
    """(mission id, who created the fleet mission) of every waiting mission now due, each claimed."""
    with sf() as db:
        rows = db.execute(
            select(FleetMissionPart.id, FleetMissionPart.dispatch_at, MissionRecord.id, MissionRecord.state)
            .join(MissionRecord, MissionRecord.id == FleetMissionPart.mission_id)
            .where(FleetMissionPart.dispatch_at.is_not(None), FleetMissionPart.dispatch_at <= utcnow())
        ).all()
        due = []
        for part_id, at, mission_id, state in rows:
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


async def delayed_starts_loop(sf: sessionmaker[Session], fleet: Dispatches, check_s: float = CHECK_S) -> None:
    """Runs until cancelled (the fleet service's background task)."""
    while True:
        wait = check_s
        try:
            await dispatch_due(sf, fleet)
            until = await asyncio.to_thread(next_due_s, sf)
            if until is not None:  # wake up when the next one is due, not up to a check later
                wait = min(check_s, max(MIN_WAIT_S, until))
        except Exception:  # a database hiccup must not end the loop
            log.exception("delayed fleet starts")
        await asyncio.sleep(wait)
