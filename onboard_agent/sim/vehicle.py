"""Kinematic bicycle at the rear axle with a lagging, rate-limited steering actuator.

    x'     = v cos(yaw)
    y'     = v sin(yaw)
    yaw'   = v tan(delta) / L
    delta' = clip((delta_cmd - delta) / tau, +-rate),  |delta| <= delta_max
    v'     = clip(v_cmd - v, +-a_max * dt) per step

Fixed step (midpoint rule for the pose), no sleeping: one step is a few float operations.

By default it is exactly the model the controller's estimator assumes. What a real machine adds, each 0 by
default (see :mod:`onboard_agent.sim.faults`):

- ``steer_bias``: the wheels stand this much (rad, left positive) off the commanded angle (a misaligned
  linkage or steering sensor).
- ``backlash``: play of this width (rad) in the steering linkage: the wheels follow a change of direction of
  the command only once the play is taken up (``delta_cmd`` goes through a dead band of +-backlash / 2).
- ``slip_long``: longitudinal wheel slip, the ground speed is ``(1 - slip_long) v``.
- ``slip_lat``: lateral slip, the body also slides to its right at ``slip_lat |v|`` (downhill on a slope).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from onboard_agent.control.base import VehicleParams
from protocol.vehicle import DEFAULT_PROFILE


@dataclass
class VehicleSim:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    v: float = 0.0
    steer: float = 0.0
    params: VehicleParams = field(default_factory=VehicleParams)
    accel_max: float = 1.0  # m/s^2
    cutter_offset: float = DEFAULT_PROFILE.cutter_offset_m  # cutter centre ahead of the rear axle (m)
    steer_bias: float = 0.0
    backlash: float = 0.0
    slip_long: float = 0.0
    slip_lat: float = 0.0
    _linkage: float = 0.0  # the command as it reaches the wheels through the play

    def step(self, steer_cmd: float, speed_cmd: float, dt: float) -> None:
        p = self.params
        if self.backlash > 0.0:
            play = self.backlash / 2.0
            self._linkage = min(max(self._linkage, steer_cmd - play), steer_cmd + play)
            steer_cmd = self._linkage
        else:
            self._linkage = steer_cmd
        steer_cmd = max(-p.max_steer, min(p.max_steer, steer_cmd + self.steer_bias))
        rate = (steer_cmd - self.steer) * (1.0 - math.exp(-dt / p.steer_tau))
        lim = p.steer_rate * dt
        self.steer += max(-lim, min(lim, rate))
        dv = speed_cmd - self.v
        lim_v = self.accel_max * dt
        self.v += max(-lim_v, min(lim_v, dv))
        ds = self.v * dt * (1.0 - self.slip_long)
        side = -self.slip_lat * abs(self.v) * dt  # to the right of the body
        dyaw = ds * math.tan(self.steer) / p.wheelbase
        mid = self.yaw + 0.5 * dyaw  # midpoint rule: second-order accurate on arcs
        self.x += ds * math.cos(mid) - side * math.sin(mid)
        self.y += ds * math.sin(mid) + side * math.cos(mid)
        self.yaw += dyaw
        if self.yaw > math.pi:
            self.yaw -= 2 * math.pi
        elif self.yaw < -math.pi:
            self.yaw += 2 * math.pi

    def cutter(self) -> tuple[float, float]:
        return (
            self.x + self.cutter_offset * math.cos(self.yaw),
            self.y + self.cutter_offset * math.sin(self.yaw),
        )
