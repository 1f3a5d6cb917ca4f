"""Ackermann steering kinematics of a four-wheel-drive mower (seed paper, section III, eqs. (1)-(3)).

The tracker commands one speed ``v`` and one steering angle ``delta`` of the equivalent bicycle (a virtual
front wheel on the centreline). This module turns that into what the drives need: the inner and outer front
wheel angles and the speed of each of the four wheels.

Geometry (left turn, instantaneous centre of rotation ICR on the left, on the rear axle line):

    tan(delta_1) = L / R3,   tan(delta_2) = L / (R3 + C)                       (1)

with ``R3`` the distance from the ICR to the inner rear wheel, ``L`` the wheelbase and ``C`` the track. The
speed is given at a reference point on the centreline at ``B`` metres ahead of the rear axle, at distance

    R = sqrt((R3 + C/2)^2 + B^2)                                               (2)

from the ICR. The body is rigid, so every point turns with the same yaw rate ``v / R`` and each wheel's speed
is proportional to its distance from the ICR (eq. (3); the paper's printed V1 is garbled, this is the
geometric form):

    V1 = sqrt(R3^2 + L^2) / R * v          inner front
    V2 = sqrt((R3 + C)^2 + L^2) / R * v    outer front
    V3 = R3 / R * v                        inner rear
    V4 = (R3 + C) / R * v                  outer rear                          (3)

A right turn is the mirror image; a negative ``v`` (reverse) flips every wheel speed's sign and leaves the
wheel angles unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocol.vehicle import VehicleProfile

# Below this steering angle (rad) the vehicle is treated as driving straight (turning radius > ~16 km).
_STRAIGHT_EPS = 1e-4


@dataclass(frozen=True)
class WheelCommand:
    """Per-wheel set-points: front wheel angles (rad, left turn positive) and wheel speeds (m/s, signed)."""

    angle_front_left: float
    angle_front_right: float
    speed_front_left: float
    speed_front_right: float
    speed_rear_left: float
    speed_rear_right: float


@dataclass(frozen=True)
class AckermannGeometry:
    """Wheelbase ``L``, track ``C`` and the speed reference point ``B`` metres ahead of the rear axle."""

    wheelbase: float = 1.6
    track: float = 1.3
    ref_offset: float = 0.0

    def __post_init__(self) -> None:
        if self.wheelbase <= 0 or self.track <= 0:
            raise ValueError("wheelbase and track must be positive")

    @classmethod
    def of(cls, profile: VehicleProfile) -> AckermannGeometry:
        """The profile's geometry, wheel speeds given at the rear-axle centre (the trackers' point)."""
        return cls(wheelbase=profile.wheelbase_m, track=profile.track_m)

    def turning_radius(self, delta: float) -> float:
        """Signed radius (m, left positive) of the rear-axle centre for a bicycle steering angle ``delta``."""
        if abs(delta) < _STRAIGHT_EPS:
            return math.inf
        return self.wheelbase / math.tan(delta)

    def wheels(self, speed: float, delta: float) -> WheelCommand:
        """Wheel angles and speeds for the bicycle speed ``speed`` (reference point) and angle ``delta``."""
        if abs(delta) >= math.pi / 2:
            raise ValueError(f"steering angle out of range: {delta!r} rad")
        if abs(delta) < _STRAIGHT_EPS:
            return WheelCommand(0.0, 0.0, speed, speed, speed, speed)
        big_l, c, b = self.wheelbase, self.track, self.ref_offset
        rc = abs(self.turning_radius(delta))  # rear-axle centre radius
        r3 = rc - c / 2.0  # inner rear wheel; negative if the ICR lies between the rear wheels
        inner_angle = math.atan2(big_l, r3)  # eq. (1)
        outer_angle = math.atan2(big_l, r3 + c)  # eq. (1)
        r = math.hypot(rc, b)  # eq. (2)
        v_inner_front = math.hypot(r3, big_l) / r * speed  # eq. (3), V1
        v_outer_front = math.hypot(r3 + c, big_l) / r * speed  # eq. (3), V2
        v_inner_rear = r3 / r * speed  # eq. (3), V3
        v_outer_rear = (r3 + c) / r * speed  # eq. (3), V4
        if delta > 0:  # left turn: the left wheels are inner
            return WheelCommand(
                inner_angle, outer_angle, v_inner_front, v_outer_front, v_inner_rear, v_outer_rear
            )
        return WheelCommand(
            -outer_angle, -inner_angle, v_outer_front, v_inner_front, v_outer_rear, v_inner_rear
        )
