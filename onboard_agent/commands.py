"""The operator's commands to the agent: e-stop and its reset, deck height, pause / resume / abort of the
mission, boundary recording and driving by hand.

:func:`execute_command` is called with the agent's loop lock held (``MowerAgent.on_command``) and answers
each command with a :class:`~protocol.messages.Reply` saying what was done, or why not.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from protocol.messages import Command, CommandName, MissionState, Reply
from protocol.mission_states import on_mower

if TYPE_CHECKING:
    from onboard_agent.agent import MowerAgent

MANUAL_HOLD_MAX_S = 2.0
"""A manual drive command moves the mower for at most this long unless it is repeated (a dead man's
button held down by the operator's client)."""


@dataclass
class ManualDrive:
    speed: float
    steer: float
    until: float


def execute_command(agent: MowerAgent, cmd: Command) -> Reply:
    """Carry out one operator command: the handler of its name (:data:`_HANDLERS`), or a refusal."""
    handler = _HANDLERS.get(cmd.command)
    if handler is None:
        return Reply(accepted=False, reason=f"unknown command {cmd.command}")
    return handler(agent, cmd)


def _estop(agent: MowerAgent, cmd: Command) -> Reply:
    agent.safety.emergency_stop(f"remote e-stop by {cmd.issued_by or 'operator'}")
    return Reply(accepted=True, reason="emergency stop latched")


def _estop_reset(agent: MowerAgent, cmd: Command) -> Reply:
    ok = agent.safety.reset_estop(estop_pressed=False)
    if ok:
        agent.motors.reset_faults()  # the drives were quick-stopped
    return Reply(accepted=ok, reason="" if ok else "the e-stop input is still pressed")


def _running(agent: MowerAgent) -> bool:
    return agent.mission is not None and agent.mission.state == MissionState.running


def _record_boundary_start(agent: MowerAgent, cmd: Command) -> Reply:
    if _running(agent):
        return Reply(accepted=False, reason="pause or finish the mission before recording a boundary")
    agent.recording = []
    return Reply(accepted=True, reason="recording RTK-fixed positions")


def _record_boundary_stop(agent: MowerAgent, cmd: Command) -> Reply:
    if agent.recording is None:
        return Reply(accepted=False, reason="no boundary recording in progress")
    points, agent.recording = agent.recording, None
    return Reply(accepted=True, data={"points": [list(p) for p in points]})


def _manual_drive(agent: MowerAgent, cmd: Command) -> Reply:
    if _running(agent):
        return Reply(accepted=False, reason="pause the mission before driving by hand")
    if cmd.speed_mps is None or cmd.steering_deg is None:
        return Reply(accepted=False, reason="manual_drive needs speed_mps and steering_deg")
    limit = agent.config.manual_speed_mps
    if abs(cmd.speed_mps) > limit:
        return Reply(accepted=False, reason=f"this mower drives by hand at most {limit:g} m/s")
    hold = min(cmd.duration_s or 0.5, MANUAL_HOLD_MAX_S)
    agent.manual = ManualDrive(cmd.speed_mps, math.radians(cmd.steering_deg), agent.t + hold)
    return Reply(accepted=True, reason=f"driving for {hold:g} s unless repeated")


def _deck_height(agent: MowerAgent, cmd: Command) -> Reply:
    if cmd.deck_height_cm is None:
        return Reply(accepted=False, reason="deck_height needs deck_height_cm (8 to 30)")
    low, high = agent.profile.deck_height_cm
    if not low <= cmd.deck_height_cm <= high:
        return Reply(accepted=False, reason=f"this deck sets {low:g} to {high:g} cm")
    try:
        agent.motors.set_deck_height(cmd.deck_height_cm)
    except ValueError as exc:
        return Reply(accepted=False, reason=str(exc))
    agent.deck_height_cm = cmd.deck_height_cm
    return Reply(accepted=True)


def _mission_command(agent: MowerAgent, cmd: Command) -> Reply:
    """Pause, resume or abort the mission in progress (the one named, if the command names one)."""
    m = agent.mission
    if m is None or not on_mower(m.state):
        return Reply(accepted=False, reason="no mission in progress")
    if cmd.mission_id is not None and cmd.mission_id != m.order.mission_id:
        return Reply(accepted=False, reason=f"mission {cmd.mission_id} is not the one in progress")
    if cmd.command == CommandName.pause:
        agent._set_state(m, MissionState.paused, f"paused by {cmd.issued_by}")
    elif cmd.command == CommandName.resume:
        agent.motors.reset_faults()
        # cleared at the next control cycle, once the supervisor has seen the present inputs (this command
        # itself came over the link, so a lost link is back)
        agent._resume_requested = True
        agent._set_state(m, MissionState.running, f"resumed by {cmd.issued_by}")
    else:
        agent._set_state(m, MissionState.aborted, f"aborted by {cmd.issued_by}")
        agent.finished, agent.mission = m, None
        agent.safety.set_field(None)
    agent._save()
    return Reply(accepted=True)


def _return_to_start(agent: MowerAgent, cmd: Command) -> Reply:
    """The way back is planned by the backend, which holds the field and its zones, and sent as a mission
    order of purpose ``way_back`` (``POST /api/v1/mowers/{id}/commands``); the command itself, from a
    backend that does not plan it, is answered with that."""
    return Reply(
        accepted=False,
        reason="this mower drives a way back the backend plans and sends as a mission; it plans none itself",
    )


_HANDLERS: dict[CommandName, Callable[[MowerAgent, Command], Reply]] = {
    CommandName.estop: _estop,
    CommandName.estop_reset: _estop_reset,
    CommandName.deck_height: _deck_height,
    CommandName.pause: _mission_command,
    CommandName.resume: _mission_command,
    CommandName.abort: _mission_command,
    CommandName.return_to_start: _return_to_start,
    CommandName.record_boundary_start: _record_boundary_start,
    CommandName.record_boundary_stop: _record_boundary_stop,
    CommandName.manual_drive: _manual_drive,
}
