"""The mower's nine drives and the scaling from vehicle units (m/s, rad, cm) to drive units (rpm, counts).

The seed paper (section II.1) has "a total of nine sets of motor drivers connected by CAN bus": four DC
traction motors (one per wheel), the steering mechanism of the two front wheels, and the height adjustment of
the cutting table (8 to 30 cm). The cutting blades themselves are driven by the gasoline engine through a
transmission, not by an electric motor. The default layout fills the nine nodes so:

====  ==================  ============  ===================================================================
node  name                mode          what it moves
====  ==================  ============  ===================================================================
1-4   traction_fl/fr/rl/rr profile vel.  the wheels, target in motor rpm (wheel speed x gear ratio)
5     steering            profile pos.  one drive on the steering linkage, which sets both front wheels
                                        (the Ackermann geometry is mechanical: the agent commands the
                                        equivalent bicycle angle of the kinematic model)
6-8   deck_lift_fl/fr/r   profile pos.  three lift actuators holding the cutting table level
9     blade_clutch        profile pos.  the clutch/belt tensioner between the engine and the blades:
                                        blade on = engaged position, off = 0
====  ==================  ============  ===================================================================

Every figure is configurable; a mower with another layout passes its own ``drives``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from onboard_agent.motors.cia402 import Mode


class Role(StrEnum):
    TRACTION = "traction"
    STEERING = "steering"
    DECK_LIFT = "deck_lift"
    BLADE_CLUTCH = "blade_clutch"


MODE_OF_ROLE: dict[Role, Mode] = {
    Role.TRACTION: Mode.PROFILE_VELOCITY,
    Role.STEERING: Mode.PROFILE_POSITION,
    Role.DECK_LIFT: Mode.PROFILE_POSITION,
    Role.BLADE_CLUTCH: Mode.PROFILE_POSITION,
}

WHEEL_ORDER = ("fl", "fr", "rl", "rr")
"""The order of the four wheel speeds everywhere in the motor interface: front left, front right, rear
left, rear right (the paper's V1..V4, eq. 3)."""


@dataclass(frozen=True)
class DriveSpec:
    node_id: int
    name: str
    role: Role

    @property
    def mode(self) -> Mode:
        return MODE_OF_ROLE[self.role]


def default_drives() -> tuple[DriveSpec, ...]:
    traction = tuple(DriveSpec(i + 1, f"traction_{w}", Role.TRACTION) for i, w in enumerate(WHEEL_ORDER))
    return (
        *traction,
        DriveSpec(5, "steering", Role.STEERING),
        DriveSpec(6, "deck_lift_fl", Role.DECK_LIFT),
        DriveSpec(7, "deck_lift_fr", Role.DECK_LIFT),
        DriveSpec(8, "deck_lift_r", Role.DECK_LIFT),
        DriveSpec(9, "blade_clutch", Role.BLADE_CLUTCH),
    )


@dataclass(frozen=True)
class MotorConfig:
    drives: tuple[DriveSpec, ...] = field(default_factory=default_drives)
    wheel_radius_m: float = 0.30
    gear_ratio: float = 25.0
    """Motor revolutions per wheel revolution."""
    max_wheel_speed_mps: float = 3.0
    traction_acceleration_rpm_s: int = 4000
    traction_deceleration_rpm_s: int = 8000
    """Used by ``stop()``: from 1.5 m/s (about 1200 rpm) to standstill in 0.15 s."""
    traction_quick_stop_rpm_s: int = 12000
    max_steering_rad: float = math.radians(30.0)
    steering_counts_per_rad: float = 4096 * 50 / (2 * math.pi)
    """Encoder counts of the steering drive per radian of (bicycle) steering angle."""
    steering_speed_counts_s: int = 4096 * 50 * 40 // 360
    """Profile velocity of the steering drive: about 40 deg/s of steering angle."""
    deck_min_cm: float = 8.0
    deck_max_cm: float = 30.0
    deck_counts_per_mm: float = 400.0
    deck_speed_counts_s: int = 400 * 20
    """About 2 cm/s of deck travel."""
    blade_engaged_counts: int = 20000
    blade_speed_counts_s: int = 100000
    controller_node_id: int = 0x7E
    """The node id under which the controller sends its heartbeat (the drives' handshake)."""
    drive_heartbeat_ms: int = 100
    """How often each drive sends its heartbeat; one silent for 3 periods is reported offline."""
    handshake_timeout_ms: int = 200
    """How long a drive tolerates silence from the controller before it quick-stops."""

    def __post_init__(self) -> None:
        ids = [d.node_id for d in self.drives]
        if len(set(ids)) != len(ids) or not all(1 <= i <= 127 for i in ids):
            raise ValueError(f"drive node ids must be unique and within 1..127, got {ids}")
        if self.controller_node_id in ids or not 1 <= self.controller_node_id <= 127:
            raise ValueError("the controller's node id must be within 1..127 and not a drive's")
        traction = [d for d in self.drives if d.role is Role.TRACTION]
        if len(traction) != len(WHEEL_ORDER):
            raise ValueError(f"need exactly {len(WHEEL_ORDER)} traction drives, got {len(traction)}")
        if not 0 < self.deck_min_cm < self.deck_max_cm:
            raise ValueError("deck height range must satisfy 0 < deck_min_cm < deck_max_cm")
        if self.wheel_radius_m <= 0 or self.gear_ratio <= 0:
            raise ValueError("wheel_radius_m and gear_ratio must be positive")

    def by_role(self, role: Role) -> tuple[DriveSpec, ...]:
        return tuple(d for d in self.drives if d.role is role)

    # -- scaling ------------------------------------------------------------------------------------------

    def mps_to_rpm(self, speed_mps: float) -> float:
        """Wheel surface speed to motor speed."""
        return speed_mps / (2 * math.pi * self.wheel_radius_m) * 60.0 * self.gear_ratio

    def rpm_to_mps(self, rpm: float) -> float:
        return rpm / self.gear_ratio / 60.0 * 2 * math.pi * self.wheel_radius_m

    def steering_to_counts(self, angle_rad: float) -> int:
        return round(angle_rad * self.steering_counts_per_rad)

    def counts_to_steering(self, counts: int) -> float:
        return counts / self.steering_counts_per_rad

    def deck_to_counts(self, height_cm: float) -> int:
        return round(height_cm * 10.0 * self.deck_counts_per_mm)

    def counts_to_deck(self, counts: int) -> float:
        return counts / self.deck_counts_per_mm / 10.0
