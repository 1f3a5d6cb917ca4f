"""Handing a stopped mower's unfinished part of a fleet mission to another mower.

Mower A's mission must have stopped (paused, failed or aborted: not running). Mower B is either a member
of the fleet mission whose own mission has completed, or an approved, online, idle mower whose profile
can drive A's plan (:mod:`backend.fleet.fit`). B gets a new mission on A's plan that starts at A's
current segment (``missions.segment``, what A reported last: the first segment not yet mowed to its
end), is listed in the fleet mission beside A's (``takes_over_mission_id``), and is dispatched at once;
A's mission ends handed over (aborted, if it was paused, with a reason that names B's mission).
"""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import audit
from backend.db.models import FleetMissionPart, MissionRecord, MowerRecord, PlanRecord
from backend.fleet import fit
from backend.fleet.errors import Conflict, NotFound
from backend.fleet.fleet_missions import members_of
from backend.fleet.missions import new_mission, transition
from protocol.messages import MissionState

#: the states of a mission whose remainder may be handed over (it does not drive any more)
STOPPED = (MissionState.paused, MissionState.failed, MissionState.aborted)
OPEN = ("pending", "dispatched", "running", "paused")


@dataclass(frozen=True)
class Handover:
    from_mission_id: int
    from_state: MissionState
    to_mission_id: int
    start_segment: int


def _current(db: Session, fleet_mission_id: int, mower_id: str) -> MissionRecord | None:
    """The mower's newest mission in the fleet mission."""
    chosen = [m.mission for m in members_of(db, fleet_mission_id) if m.mission.mower_id == mower_id]
    return max(chosen, key=lambda m: m.id) if chosen else None


def _check_receiver(
    db: Session, fleet_mission_id: int, mower_id: str, plan: PlanRecord, online: bool
) -> None:
    mower = db.get(MowerRecord, mower_id)
    if mower is None:
        raise NotFound(f"to_mower_id: no mower {mower_id!r}")
    own = _current(db, fleet_mission_id, mower_id)
    if own is not None and own.state != MissionState.completed.value:
        raise Conflict(
            f"mower {mower_id} has mission {own.id} in this fleet mission and it is {own.state}; "
            "it takes over only once its own region is completed"
        )
    if not mower.approved:
        raise Conflict(f"mower {mower_id} is unregistered; an admin must approve it first")
    if not online:
        raise Conflict(f"mower {mower_id} is offline")
    busy = db.scalar(
        select(MissionRecord.id).where(MissionRecord.mower_id == mower_id, MissionRecord.state.in_(OPEN))
    )
    if busy is not None:
        raise Conflict(f"mower {mower_id} is busy with mission {busy}")
    reasons = fit.mower_refusals(db, plan, mower)
    if reasons:
        raise Conflict(f"mower {mower_id} cannot drive plan {plan.id}: {'; '.join(reasons)}")


def hand_over(
    db: Session,
    fleet_mission_id: int,
    from_mower_id: str,
    to_mower_id: str,
    to_online: bool,
    user: str,
    dry_run: bool = False,
) -> Handover:
    """Creates B's mission for the rest of A's (pending; the caller dispatches it) and marks A's mission
    handed over; with ``dry_run`` only checks that it can be done (``to_mission_id`` 0). A paused
    mission of A is not ended here: the caller aborts it through its mower between the check and the
    hand-over, or, the mower being unreachable, :func:`end_paused` ends it in the database."""
    source = _current(db, fleet_mission_id, from_mower_id)
    if source is None:
        raise NotFound(
            f"from_mower_id: mower {from_mower_id!r} has no mission in fleet mission {fleet_mission_id}"
        )
    state = MissionState(source.state)
    if state not in STOPPED:
        raise Conflict(
            f"mission {source.id} of mower {from_mower_id} is {state.value}; only a paused, failed or "
            "aborted mission is handed over (pause it first)"
        )
    part = db.scalar(select(FleetMissionPart).where(FleetMissionPart.mission_id == source.id))
    assert part is not None
    taken = db.scalar(select(FleetMissionPart.id).where(FleetMissionPart.takes_over_mission_id == source.id))
    if taken is not None:
        raise Conflict(f"mission {source.id} of mower {from_mower_id} was handed over already")
    plan = db.get_one(PlanRecord, source.plan_id)
    _check_receiver(db, fleet_mission_id, to_mower_id, plan, to_online)
    start = max(0, int(source.segment or 0))
    segments = len((plan.geojson_local or {}).get("features", []))
    if segments and start >= segments:
        raise Conflict(f"mission {source.id} of mower {from_mower_id} has no segment left to mow")
    if dry_run:
        return Handover(source.id, state, 0, start)
    why = f"rest of mission {source.id} (from segment {start}) of fleet mission {fleet_mission_id}"
    successor = new_mission(db, plan.id, to_mower_id, user, why)
    successor.start_segment = start
    db.add(
        FleetMissionPart(
            fleet_mission_id=fleet_mission_id,
            position=part.position,
            mission_id=successor.id,
            takes_over_mission_id=source.id,
        )
    )
    handed = f"handed over to mower {to_mower_id} (mission {successor.id}) at segment {start}"
    source.reason = f"{source.reason}; {handed}" if source.reason else handed
    audit.record(
        db,
        user,
        "fleet_mission.reassign",
        f"fleet mission {fleet_mission_id}",
        detail=f"mission {source.id} on {from_mower_id} -> mission {successor.id} on {to_mower_id}",
    )
    db.commit()
    return Handover(source.id, state, successor.id, start)


def end_paused(db: Session, mission_id: int, user: str, reason: str) -> None:
    """A paused mission whose mower cannot be reached ends here (aborted, saying why)."""
    mission = db.get_one(MissionRecord, mission_id)
    if mission.state == MissionState.paused.value:
        transition(db, mission, MissionState.aborted, user, reason)
        db.commit()
