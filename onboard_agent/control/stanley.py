"""Stanley controller for forward driving (Thrun et al. 2006, Hoffmann et al. 2007).

Reference point: the front axle centre. With ``psi_e`` the heading of the path minus the vehicle heading,
``e`` the front-axle cross-track error (left positive) and ``v`` the speed,

    delta = psi_e + atan2(-k e, k_s + |v|) + delta_ff,      delta_ff = atan(L kappa)

(``delta_ff``: curvature feed-forward at the front axle). Not for reverse: referenced to the then trailing
front axle, the law is unstable; the path follower hands reverse legs to a tracker that supports them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard_agent.control.base import PathRef, VehicleState, clamp
from onboard_agent.control.path import wrap_angle


@dataclass
class StanleyController:
    wheelbase: float = 1.6
    max_steer: float = math.radians(30.0)
    k: float = 1.2  # 1/s, gain on the cross-track error
    k_soft: float = 0.8  # m/s, softening at low speed
    name: str = "stanley"
    supports_reverse: bool = False
    models_delay: bool = False
    fix_gain: float = 1.0

    def reset(self) -> None:
        pass

    def steer(self, state: VehicleState, ref: PathRef, dt: float) -> tuple[float, float]:
        if ref.direction < 0:
            raise ValueError("Stanley is a forward-only tracker")
        fx = state.x + self.wheelbase * math.cos(state.yaw)
        fy = state.y + self.wheelbase * math.sin(state.yaw)
        p = ref.project(fx, fy)
        psi_e = wrap_angle(p.heading - state.yaw)
        delta = psi_e + math.atan2(-self.k * p.e, self.k_soft + abs(state.v))
        delta += math.atan(self.wheelbase * p.curvature)
        return clamp(delta, self.max_steer), ref.speed
