"""The mission state machine: which transitions exist, and every transition persisted with who and why."""

from __future__ import annotations

from sqlalchemy.orm import Session

from backend import audit
from backend.db.models import MissionRecord, MissionTransition
from backend.db.types import utcnow
from protocol.messages import MissionState as S
from protocol.mission_states import TERMINAL

ALLOWED: dict[S, set[S]] = {
    S.pending: {S.dispatched, S.failed, S.aborted},
    S.dispatched: {S.running, S.paused, S.completed, S.aborted, S.failed},
    S.running: {S.paused, S.completed, S.aborted, S.failed},
    S.paused: {S.running, S.completed, S.aborted, S.failed},
    S.completed: set(),
    S.aborted: set(),
    S.failed: set(),
}


class TransitionError(ValueError):
    pass


def can_transition(current: S, target: S) -> bool:
    return target in ALLOWED[current]


def transition(db: Session, mission: MissionRecord, target: S, by: str, reason: str = "") -> bool:
    """Moves the mission to ``target`` and records it; returns False when it is already there.

    The caller commits, so the transition and what caused it are stored together or not at all.
    """
    current = S(mission.state)
    if current == target:
        return False
    if not can_transition(current, target):
        raise TransitionError(f"mission {mission.id} is {current.value}; it cannot become {target.value}")
    db.add(
        MissionTransition(
            mission_id=mission.id,
            from_state=current.value,
            to_state=target.value,
            by=by,
            reason=reason[:2000],
        )
    )
    mission.state = target.value
    if reason or target in TERMINAL:
        mission.reason = reason
    now = utcnow()
    if target == S.running and mission.started_at is None:
        mission.started_at = now
    if target in TERMINAL:
        mission.ended_at = now
    mission.updated_at = now
    return True


def new_mission(db: Session, plan_id: int, mower_id: str, by: str, why: str = "created") -> MissionRecord:
    """A pending mission of `plan_id` on `mower_id`, its first transition and its audit line (the caller
    commits)."""
    m = MissionRecord(plan_id=plan_id, mower_id=mower_id, state=S.pending.value, created_by=by)
    db.add(m)
    db.flush()
    db.add(MissionTransition(mission_id=m.id, from_state="", to_state=S.pending.value, by=by, reason=why))
    audit.record(db, by, "mission.create", f"mission {m.id}", detail=f"plan {plan_id} on {mower_id}")
    return m
