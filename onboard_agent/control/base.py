"""The common controller interface: ``steer(state, ref, dt) -> (steering_angle, speed)``.

Every tracker sees the same two things: the vehicle state (rear-axle pose, signed speed, modelled steering
angle) and a :class:`PathRef` (the leg being driven, its direction of travel, the speed set-point and an edge
hint for cheap projections). Each tracker projects whichever reference point it needs (rear axle, front axle,
look-ahead point) onto the leg itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from onboard_agent.control.path import LegPath, Projection
from protocol.vehicle import DEFAULT_PROFILE, VehicleProfile


@dataclass(frozen=True)
class VehicleParams:
    """Vehicle and actuator constants the trackers and the estimator rely on, from a
    :class:`~protocol.vehicle.VehicleProfile` (the defaults are those of the default profile)."""

    wheelbase: float = DEFAULT_PROFILE.wheelbase_m
    max_steer: float = DEFAULT_PROFILE.max_steer_rad
    steer_tau: float = DEFAULT_PROFILE.steer_tau_s  # first-order steering lag (s)
    steer_rate: float = math.radians(DEFAULT_PROFILE.steer_rate_deg_s)  # steering rate limit (rad/s)

    @classmethod
    def of(cls, profile: VehicleProfile) -> VehicleParams:
        return cls(
            wheelbase=profile.wheelbase_m,
            max_steer=profile.max_steer_rad,
            steer_tau=profile.steer_tau_s,
            steer_rate=math.radians(profile.steer_rate_deg_s),
        )

    @property
    def min_turn_radius(self) -> float:
        return self.wheelbase / math.tan(self.max_steer)


@dataclass
class VehicleState:
    """Rear-axle centre pose in the local frame, signed speed (m/s, reverse < 0) and steering angle (rad)."""

    x: float
    y: float
    yaw: float
    v: float = 0.0
    steer: float = 0.0
    t: float = 0.0


@dataclass
class PathRef:
    path: LegPath
    direction: int  # +1 forward, -1 reverse
    speed: float  # signed speed set-point (m/s)
    hint: int = 0  # edge index near the rear axle

    def project(self, x: float, y: float) -> Projection:
        return self.path.project(x, y, self.hint)


class Controller(Protocol):
    name: str
    supports_reverse: bool
    models_delay: bool  # the estimator then predicts the pose over the known GNSS latency
    fix_gain: float  # share of each fix the estimator takes (1: reset to it; less: blend with the prediction)

    def steer(self, state: VehicleState, ref: PathRef, dt: float) -> tuple[float, float]: ...

    def reset(self) -> None: ...


def clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def travel_yaw(yaw: float, direction: int) -> float:
    """Direction of travel of a vehicle with body heading ``yaw`` driving in ``direction``."""
    return yaw if direction > 0 else yaw + math.pi
