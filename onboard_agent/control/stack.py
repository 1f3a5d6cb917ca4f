"""The onboard tracking stack in one object: NMEA in, steering and speed out.

What a mission executor drives (and what the simulator drives, so both run the same code)::

    plan = load_plan("plan.geojson")                      # WGS84 plan: its frame comes with it
    stack = TrackingStack(plan, make_controller("lqr"), frame=plan.frame, latency_s=0.1)
    # whenever bytes arrive from the receiver:
    stack.feed_nmea(data, t)
    # every control period (e.g. 20 Hz):
    cmd = stack.step(t, dt)          # Command(steer rad, speed m/s signed) -> kinematics -> drives
    stack.status                     # FollowerStatus: segment, seq, kind, cutting, direction, cross-track,
                                     # progress_m / fraction, state tracking|stopping|done
    stack.autonomous(t), stack.gate.reason(t)

Autonomy is gated on RTK fixed (debounced); without it the follower brakes to a stop and holds its place on
the plan, then continues when the gate opens again. Without a dual-antenna heading the stack creeps straight
at ``acquire_speed`` until the course over ground gives one. With ``antenna_height`` and a receiver that
reports roll and pitch (PASHR), each fix is tilt-compensated: on a slope the antenna leans downhill of the
ground point by its height times the sine of the tilt.
"""

from __future__ import annotations

import math

from onboard_agent.control.base import Controller, VehicleParams, VehicleState
from onboard_agent.control.estimator import PoseEstimator
from onboard_agent.control.follower import Command, FollowerStatus, PathFollower
from onboard_agent.gps.gate import FixGate
from onboard_agent.gps.heading import HeadingSelector
from onboard_agent.gps.receiver import GnssReceiver
from onboard_agent.plan import Plan
from protocol.geo import LocalFrame


class TrackingStack:
    def __init__(
        self,
        plan: Plan,
        controller: Controller,
        *,
        frame: LocalFrame,
        speed: float = 1.5,
        params: VehicleParams | None = None,
        latency_s: float = 0.1,
        antenna_offset: float = 0.0,
        antenna_height: float = 0.0,
        fix_gain: float | None = None,
        gnss_rate_hz: float = 5.0,
        gate: FixGate | None = None,
        acquire_speed: float = 0.4,
    ) -> None:
        self.params = params or VehicleParams()
        max_age = max(0.6, 2.5 / gnss_rate_hz)  # a fix (or heading) older than 2.5 periods is stale
        self.receiver = GnssReceiver(frame, HeadingSelector(max_age_s=max_age))
        self.gate = gate or FixGate(max_age_s=max_age)
        self.estimator = PoseEstimator(
            self.params,
            latency_s=latency_s if controller.models_delay else 0.0,
            fix_gain=fix_gain or controller.fix_gain,
        )
        self.follower = PathFollower(plan, controller, speed)
        self.antenna_offset = antenna_offset
        self.antenna_height = antenna_height
        self.attitude_max_age = max_age
        self.acquire_speed = acquire_speed
        self.command = Command(0.0, 0.0)

    @property
    def status(self) -> FollowerStatus | None:
        return self.follower.status

    @property
    def done(self) -> bool:
        return self.follower.done

    def autonomous(self, t: float) -> bool:
        return self.gate.ok(t)

    def pose(self, t: float) -> VehicleState:
        return self.estimator.predict(t)

    def feed_nmea(self, data: bytes, t: float) -> None:
        """Bytes from the receiver, received at ``t`` (seconds, the same clock as :meth:`step`)."""
        if not self.receiver.feed(data, t):
            return
        fix = self.receiver.fix
        assert fix is not None
        self.gate.update(t, fix.quality)
        if fix.quality not in (4, 5):
            return
        heading = self.receiver.heading.yaw(t, self.follower.path.direction)
        yaw = heading[0] if heading is not None else self.estimator.predict(t).yaw
        x = fix.x - self.antenna_offset * math.cos(yaw)
        y = fix.y - self.antenna_offset * math.sin(yaw)
        x, y = self._untilted(x, y, yaw, t)
        if heading is not None:
            self.estimator.fix(t, x, y, yaw)
        else:
            self.estimator.fix_position(t, x, y)

    def _untilted(self, x: float, y: float, yaw: float, t: float) -> tuple[float, float]:
        """The antenna position less its lever arm on a slope (tilt compensation): an antenna ``h`` above
        the ground leans with the mower, ``-h sin(pitch)`` forward and ``h sin(roll)`` to the right
        (roll right side down, pitch bow up, from the receiver's IMU). Without a recent attitude, as is."""
        att = self.receiver.attitude
        if self.antenna_height <= 0.0 or att is None or t - att.t > self.attitude_max_age:
            return x, y
        fwd = -self.antenna_height * math.sin(att.pitch)
        right = self.antenna_height * math.sin(att.roll)
        c, s = math.cos(yaw), math.sin(yaw)
        return x - fwd * c - right * s, y - fwd * s + right * c

    def step(self, t: float, dt: float) -> Command:
        """One control period: estimated pose -> follower -> command (also fed back to the estimator)."""
        state = self.estimator.predict(t)
        if self.estimator.valid:
            self.follower.paused = not self.gate.ok(t)
            self.command = self.follower.update(state, dt)
        elif self.gate.ok(t):
            # no heading yet (no dual antenna): creep straight until the course over ground is usable
            self.command = Command(0.0, self.follower.path.direction * self.acquire_speed)
        else:
            self.command = Command(self.command.steer, 0.0)
        self.estimator.command(t, self.command.steer, self.command.speed)
        return self.command
