"""Drives for the simulator: they take the commands, apply the limits, and report them.

No dynamics here beyond the command limits: the vehicle simulator models the lag and rate of the real
machine. What is modelled is the drives' side of the handshake, in the caller's clock: if the controller's
:meth:`~SimulatedDrives.heartbeat` stops for longer than the handshake timeout, :meth:`~SimulatedDrives.check`
quick-stops the drives as the real ones do, so a simulated loop that hangs is caught the same way.
"""

from __future__ import annotations

from collections.abc import Sequence

from onboard_agent.motors.cia402 import State
from onboard_agent.motors.config import DriveSpec, MotorConfig, Role
from onboard_agent.motors.interface import (
    DriveStatus,
    MotorError,
    MotorStatus,
    checked_deck_height,
    checked_steering,
    checked_wheel_speeds,
)
from onboard_agent.watchdog import Watchdog


class SimulatedDrives:
    """A :class:`~onboard_agent.motors.interface.MotorInterface` without a bus."""

    def __init__(self, config: MotorConfig | None = None, *, initial_deck_cm: float | None = None) -> None:
        self.config = config or MotorConfig()
        self._wheels: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self._steering = 0.0
        self._deck = checked_deck_height(
            self.config.deck_max_cm if initial_deck_cm is None else initial_deck_cm, self.config
        )
        self._blade = False
        self._state = State.SWITCH_ON_DISABLED
        self._fault: str | None = None
        self._handshake = Watchdog(self.config.handshake_timeout_ms / 1000.0)
        self.heartbeats = 0

    # -- MotorInterface -----------------------------------------------------------------------------------

    def start(self) -> None:
        if self._state is not State.SWITCH_ON_DISABLED:
            return
        self._zero()
        self._state = State.OPERATION_ENABLED

    def set_wheel_speeds(self, speeds_mps: Sequence[float]) -> None:
        speeds = checked_wheel_speeds(speeds_mps, self.config)
        if self._accepting():
            self._wheels = speeds

    def set_steering_angle(self, angle_rad: float) -> None:
        angle = checked_steering(angle_rad, self.config)
        if self._accepting():
            self._steering = angle

    def set_deck_height(self, height_cm: float) -> None:
        height = checked_deck_height(height_cm, self.config)
        if self._accepting():
            self._deck = height

    def set_blade(self, on: bool) -> None:
        if self._accepting():
            self._blade = bool(on)

    def stop(self) -> None:
        self._wheels = (0.0, 0.0, 0.0, 0.0)
        self._blade = False

    def quick_stop(self) -> None:
        self.stop()
        if self._state is State.OPERATION_ENABLED:
            self._state = State.QUICK_STOP_ACTIVE

    def reset_faults(self) -> None:
        if self._state in (State.QUICK_STOP_ACTIVE, State.FAULT):
            self._zero()
            self._fault = None
            self._state = State.OPERATION_ENABLED

    def heartbeat(self, now: float) -> None:
        self.check(now)
        self._handshake.kick(now)
        self.heartbeats += 1

    def status(self) -> MotorStatus:
        enabled = self._state is State.OPERATION_ENABLED
        drives = tuple(
            DriveStatus(d.node_id, d.name, d.role, self._state, True, *self._values(d), self._fault)
            for d in self.config.drives
        )
        return MotorStatus(
            wheel_speeds_mps=self._wheels,
            steering_rad=self._steering,
            deck_height_cm=self._deck,
            blade_on=self._blade,
            ready=enabled,
            faults=() if self._fault is None else (self._fault,),
            drives=drives,
        )

    def close(self) -> None:
        self.stop()
        self._state = State.SWITCH_ON_DISABLED

    # -- simulation ---------------------------------------------------------------------------------------

    def check(self, now: float) -> None:
        """The drives' handshake: quick-stop if the controller has been silent for too long."""
        if self._state is State.OPERATION_ENABLED and self._handshake.expired(now):
            age_ms = self._handshake.age(now) * 1000
            self.quick_stop()
            self._fault = f"controller heartbeat lost for {age_ms:.0f} ms: drives quick-stopped"
            self._handshake.disarm()

    def inject_fault(self, message: str) -> None:
        """Make every drive fault (a test of the agent's fault handling)."""
        self.stop()
        self._state = State.FAULT
        self._fault = message

    # -- helpers ------------------------------------------------------------------------------------------

    def _accepting(self) -> bool:
        if self._state is State.SWITCH_ON_DISABLED:
            raise MotorError("drives not started: call start() first")
        return self._state is State.OPERATION_ENABLED

    def _zero(self) -> None:
        self._wheels = (0.0, 0.0, 0.0, 0.0)
        self._blade = False

    def _values(self, drive: DriveSpec) -> tuple[float, float]:
        role = drive.role
        if role is Role.TRACTION:
            v = self._wheels[self.config.by_role(Role.TRACTION).index(drive)]
        elif role is Role.STEERING:
            v = self._steering
        elif role is Role.DECK_LIFT:
            v = self._deck
        else:
            v = 1.0 if self._blade else 0.0
        return v, v
