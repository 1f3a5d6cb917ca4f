"""Pose estimation between GNSS fixes: dead reckoning with the commands sent, optional latency compensation.

Every control period the estimator integrates the kinematic bicycle (rear axle) with the speed command and a
model of the steering actuator (first-order lag ``tau`` and rate limit, the same structure as the vehicle's).
A GNSS fix resets the pose. With ``latency_s`` > 0 the fix is taken as measured ``latency_s`` before it
arrived and is carried forward to now over the commands sent since (state extrapolation over the known delay).
"""

from __future__ import annotations

import math
from collections import deque

from onboard_agent.control.base import VehicleParams, VehicleState


def integrate(
    x: float, y: float, yaw: float, v: float, delta: float, dt: float, wheelbase: float
) -> tuple[float, float, float]:
    """Exact arc step of the rear-axle bicycle over ``dt`` at constant ``v`` and ``delta``."""
    w = v * math.tan(delta) / wheelbase
    if abs(w * dt) < 1e-9:
        return x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw), yaw
    yaw2 = yaw + w * dt
    r = v / w
    return x + r * (math.sin(yaw2) - math.sin(yaw)), y - r * (math.cos(yaw2) - math.cos(yaw)), yaw2


class PoseEstimator:
    def __init__(
        self, params: VehicleParams | None = None, latency_s: float = 0.0, fix_gain: float = 1.0
    ) -> None:
        if not 0.0 < fix_gain <= 1.0:
            raise ValueError("fix_gain must be in (0, 1]")
        self.params = params or VehicleParams()
        self.latency_s = latency_s
        self.fix_gain = fix_gain
        self.valid = False
        self._x = self._y = self._yaw = 0.0
        self._t = 0.0
        self._v = 0.0  # speed command in force
        self._steer = 0.0  # modelled actual steering angle
        self._steer_cmd = 0.0
        # (t_start, v, steer) of each past control interval, for replaying over the latency
        self._history: deque[tuple[float, float, float]] = deque(maxlen=64)

    def _advance_actuator(self, dt: float) -> None:
        p = self.params
        target = self._steer + (self._steer_cmd - self._steer) * (1.0 - math.exp(-dt / p.steer_tau))
        step = max(-p.steer_rate * dt, min(p.steer_rate * dt, target - self._steer))
        self._steer = max(-p.max_steer, min(p.max_steer, self._steer + step))

    def predict(self, t: float) -> VehicleState:
        """Pose at time ``t`` (advances the internal state; call with non-decreasing times)."""
        dt = t - self._t
        if dt > 0:
            self._x, self._y, self._yaw = integrate(
                self._x, self._y, self._yaw, self._v, self._steer, dt, self.params.wheelbase
            )
            self._advance_actuator(dt)
            self._t = t
        return VehicleState(self._x, self._y, self._yaw, self._v, self._steer, self._t)

    def command(self, t: float, steer_cmd: float, speed_cmd: float) -> None:
        """The command sent at ``t``; it holds until the next one."""
        self.predict(t)
        self._steer_cmd = steer_cmd
        self._v = speed_cmd
        self._history.append((t, self._v, self._steer))

    def fix_position(self, t_now: float, x: float, y: float) -> None:
        """A position-only fix (no heading source): the yaw stays dead-reckoned. Needs a prior full fix."""
        if self.valid:
            state = self.predict(t_now)
            self.fix(t_now, x, y, state.yaw - self._yaw_change_over_latency(t_now))

    def _yaw_change_over_latency(self, t_now: float) -> float:
        if self.latency_s <= 0.0:
            return 0.0
        w = self._v * math.tan(self._steer) / self.params.wheelbase
        return w * self.latency_s

    def fix(self, t_now: float, x: float, y: float, yaw: float) -> None:
        """A GNSS pose (rear-axle reference) received at ``t_now``."""
        self.predict(t_now)
        t_meas = t_now - self.latency_s
        if self.latency_s > 0.0 and self._history:
            hist = list(self._history)
            for i, (t0, v, steer) in enumerate(hist):
                t1 = hist[i + 1][0] if i + 1 < len(hist) else t_now
                a, b = max(t0, t_meas), min(t1, t_now)
                if b > a:
                    x, y, yaw = integrate(x, y, yaw, v, steer, b - a, self.params.wheelbase)
        g = self.fix_gain if self.valid else 1.0
        self._x += g * (x - self._x)
        self._y += g * (y - self._y)
        self._yaw += g * math.atan2(math.sin(yaw - self._yaw), math.cos(yaw - self._yaw))
        self.valid = True
