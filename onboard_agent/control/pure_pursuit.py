"""Pure pursuit with a speed-scheduled look-ahead, forward and reverse (Coulter 1992).

From the rear axle, aim at the point of the path ``L_d`` ahead along the direction of travel, with

    L_d = clip(k_v * |v| + L_0, L_min, L_max)
    kappa = 2 sin(eta) / l_d,    delta = s * atan(L * kappa)

where ``eta`` is the bearing of the goal point relative to the direction of travel, ``l_d`` its distance and
``s`` = +1 forward, -1 reverse (backward the heading answers the steering angle with the opposite sign; the
rear axle is then the leading axle). Linearised on a straight line the closed loop is
e'' + (2 v / L_d) e' + (2 v^2 / L_d^2) e = 0: damping 1/sqrt(2) at any speed, bandwidth v / L_d.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard_agent.control.base import PathRef, VehicleState, clamp, travel_yaw


@dataclass
class PurePursuitController:
    wheelbase: float = 1.6
    max_steer: float = math.radians(30.0)
    k_v: float = 1.0  # s
    lookahead_0: float = 0.6  # m
    lookahead_min: float = 1.2  # m
    lookahead_max: float = 6.0  # m
    name: str = "pure_pursuit"
    supports_reverse: bool = True
    models_delay: bool = False
    fix_gain: float = 1.0

    def reset(self) -> None:
        pass

    def lookahead(self, speed: float) -> float:
        return min(max(self.k_v * abs(speed) + self.lookahead_0, self.lookahead_min), self.lookahead_max)

    def steer(self, state: VehicleState, ref: PathRef, dt: float) -> tuple[float, float]:
        p = ref.project(state.x, state.y)
        speed = state.v if abs(state.v) > abs(ref.speed) else ref.speed
        gx, gy, _ = ref.path.point_at(p.s + self.lookahead(speed))
        dx, dy = gx - state.x, gy - state.y
        dist = max(math.hypot(dx, dy), 1e-3)
        eta = math.atan2(dy, dx) - travel_yaw(state.yaw, ref.direction)
        kappa = 2.0 * math.sin(eta) / dist
        delta = math.atan(self.wheelbase * kappa)
        return clamp(ref.direction * delta, self.max_steer), ref.speed
