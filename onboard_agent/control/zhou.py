"""The seed paper's piecewise steering law (Zhou, Zhu, Yang, section V, eqs. (7)-(12)).

With ``d`` the distance bias (left of the path positive), ``alpha`` the angle deviation (left positive) and
``theta`` the steering angle (left positive), forward:

    |d| <= d_min:          theta = -(theta_max * d / d_min + alpha)                                  (7)
    d_min < d < d_max:     theta = theta_max if |alpha| >= pi/2; -theta_max if 0 < alpha < pi/2;
                           -alpha - theta_max if -pi/2 < alpha <= 0                                  (8)
    d >= d_max:            theta = theta_max if |alpha| >= pi/2 else -theta_max                      (9)
    d < -d_min:            the mirror image of (8) and (9)                                       (10), (11)

then ``|theta| <= theta_max``. The printed eq. (10) swaps the two alpha conditions of (8); the law has to be
odd, theta(-d, -alpha) = -theta(d, alpha), so (10) and (11) are implemented as the mirror of (8) and (9).

Backward, eq. (12) replaces alpha by alpha' = alpha + pi (wrapped into (-pi, pi]). That alone is not enough:
driving backward the heading responds to the steering angle with the opposite sign, so the steering sign flips
too, and the reference point is the rear axle, which is the leading axle in reverse (d and alpha measured
there, left of the direction of travel). ``naive_reverse=True`` keeps the forward sign, as eq. (12) read alone
suggests; it diverges (see the tests).

Linearised around the path, (7) gives e'' + (v/L) e' + (v^2 theta_max / (L d_min)) e = 0, so the damping ratio
is 1 / (2 sqrt(L theta_max / d_min)): a small d_min is under-damped and, with the steering lag and GNSS
latency, limit-cycles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard_agent.control.base import PathRef, VehicleState, clamp
from onboard_agent.control.path import wrap_angle

HALF_PI = math.pi / 2


def reverse_angle(alpha: float) -> float:
    """Eq. (12): the angle deviation seen when driving backward."""
    a = alpha + math.pi
    if a > math.pi:
        a -= 2 * math.pi
    elif a < -math.pi:
        a += 2 * math.pi
    return a


def zhou_law(d: float, alpha: float, theta_max: float, d_min: float, d_max: float) -> float:
    """Eqs. (7)-(11): steering angle for distance bias ``d`` and angle deviation ``alpha``."""
    if abs(d) <= d_min:
        theta = -(theta_max * d / d_min + alpha)  # (7)
    elif d < 0:
        return -zhou_law(-d, -alpha, theta_max, d_min, d_max)  # (10), (11) by symmetry
    elif abs(alpha) >= HALF_PI:
        theta = theta_max  # (8), (9) first line
    elif d >= d_max:
        theta = -theta_max  # (9)
    elif alpha > 0:
        theta = -theta_max  # (8)
    else:
        theta = -alpha - theta_max  # (8)
    return clamp(theta, theta_max)


@dataclass
class ZhouController:
    theta_max: float = math.radians(30.0)
    d_min: float = 1.0
    d_max: float = 2.0
    naive_reverse: bool = False
    name: str = "zhou"
    supports_reverse: bool = True
    models_delay: bool = False
    fix_gain: float = 1.0

    def reset(self) -> None:
        pass

    def steer(self, state: VehicleState, ref: PathRef, dt: float) -> tuple[float, float]:
        p = ref.project(state.x, state.y)  # rear axle
        alpha = wrap_angle(state.yaw - p.heading)
        if ref.direction > 0:
            return zhou_law(p.e, alpha, self.theta_max, self.d_min, self.d_max), ref.speed
        theta = zhou_law(p.e, reverse_angle(alpha), self.theta_max, self.d_min, self.d_max)
        return (theta if self.naive_reverse else -theta), ref.speed
