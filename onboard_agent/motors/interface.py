"""What the control loop and the mission executor may ask of the motors, whatever drives them.

Two implementations: ``CanDrives`` (the nine CiA 402 drives over CAN) and ``SimulatedDrives`` (for the
vehicle simulator). Both validate commands the same way, with the helpers below.

Units at this interface are the vehicle's: wheel speeds in m/s (front left, front right, rear left,
rear right, positive forward), the steering angle in radians (the bicycle-model angle, positive to the
left), the deck height in centimetres above the ground.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from onboard_agent.motors.cia402 import State
from onboard_agent.motors.config import WHEEL_ORDER, MotorConfig, Role


class MotorError(RuntimeError):
    """The drives cannot do what was asked (bring-up failed, a drive is missing or faulted)."""


class DeckHeightError(ValueError):
    """A deck height outside the cutting table's range (the paper's 8 to 30 cm)."""


@dataclass(frozen=True)
class DriveStatus:
    """One drive as last reported. ``target`` and ``actual`` are in vehicle units for its role: m/s
    (traction), rad (steering), cm (deck lift), 0..1 of the engaged travel (blade clutch)."""

    node_id: int
    name: str
    role: Role
    state: State
    online: bool
    target: float
    actual: float
    fault: str | None = None


@dataclass(frozen=True)
class MotorStatus:
    wheel_speeds_mps: tuple[float, float, float, float]
    steering_rad: float
    deck_height_cm: float
    blade_on: bool
    ready: bool
    """Every drive online and in OPERATION_ENABLED: the vehicle can move as commanded."""
    faults: tuple[str, ...] = ()
    drives: tuple[DriveStatus, ...] = field(default=())

    def telemetry(self) -> dict[str, Any]:
        return {
            "wheel_speeds_mps": dict(zip(WHEEL_ORDER, self.wheel_speeds_mps, strict=True)),
            "steering_deg": math.degrees(self.steering_rad),
            "deck_height_cm": self.deck_height_cm,
            "blade_on": self.blade_on,
            "ready": self.ready,
            "faults": list(self.faults),
            "drives": {d.name: d.state.value for d in self.drives},
        }


@runtime_checkable
class MotorInterface(Protocol):
    """The motors as the agent's main loop sees them.

    Set-points (``set_*``) are stored and sent on the next :meth:`heartbeat`, which the control loop calls
    once per cycle; :meth:`stop` and :meth:`quick_stop` act at once, without waiting for the cycle.
    """

    def start(self) -> None:
        """Bring the drives up (configure, enable) with zero set-points; raises :class:`MotorError`."""

    def set_wheel_speeds(self, speeds_mps: Sequence[float]) -> None:
        """Four wheel speeds in m/s (fl, fr, rl, rr); each is clamped to the configured maximum."""

    def set_steering_angle(self, angle_rad: float) -> None:
        """The bicycle steering angle in radians, clamped to the steering limit."""

    def set_deck_height(self, height_cm: float) -> None:
        """Cutting table height; raises :class:`DeckHeightError` outside the configured range."""

    def set_blade(self, on: bool) -> None: ...

    def stop(self) -> None:
        """Traction to 0 and blade off, now. The drives stay enabled; new set-points move them again."""

    def quick_stop(self) -> None:
        """Emergency: every drive to CiA 402 quick stop. Only :meth:`reset_faults` re-enables them."""

    def reset_faults(self) -> None:
        """Acknowledge drive faults and quick stops and re-enable the drives (set-points are zeroed)."""

    def heartbeat(self, now: float) -> None:
        """Once per control cycle: send the set-points and the handshake (``now``: the loop's clock)."""

    def status(self) -> MotorStatus: ...

    def close(self) -> None: ...


def checked_wheel_speeds(
    speeds_mps: Sequence[float], config: MotorConfig
) -> tuple[float, float, float, float]:
    values = tuple(float(v) for v in speeds_mps)
    if len(values) != len(WHEEL_ORDER):
        raise ValueError(
            f"need {len(WHEEL_ORDER)} wheel speeds ({', '.join(WHEEL_ORDER)}), got {len(values)}"
        )
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"wheel speeds must be finite numbers, got {values}")
    limit = config.max_wheel_speed_mps
    fl, fr, rl, rr = (min(limit, max(-limit, v)) for v in values)
    return (fl, fr, rl, rr)


def checked_steering(angle_rad: float, config: MotorConfig) -> float:
    angle = float(angle_rad)
    if not math.isfinite(angle):
        raise ValueError(f"steering angle must be a finite number of radians, got {angle_rad!r}")
    return min(config.max_steering_rad, max(-config.max_steering_rad, angle))


def checked_deck_height(height_cm: float, config: MotorConfig) -> float:
    height = float(height_cm)
    if not (math.isfinite(height) and config.deck_min_cm <= height <= config.deck_max_cm):
        raise DeckHeightError(
            f"deck height {height_cm!r} cm is out of range: the cutting table moves from "
            f"{config.deck_min_cm:g} to {config.deck_max_cm:g} cm"
        )
    return height
