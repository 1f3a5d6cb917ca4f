"""The simulated world of a live simulated mower: the vehicle, its GNSS receiver (NMEA out) and its radar.

Unlike :func:`onboard_agent.sim.runner.simulate` (a whole plan as fast as possible), this is stepped by the
agent's main loop in (scaled) real time, through the same interfaces the real machine has: NMEA bytes in,
drive setpoints out. Faults can be injected while it runs (GNSS outage or RTK float, an obstacle ahead).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from onboard_agent.control.base import VehicleParams
from onboard_agent.sim.faults import SimFault
from onboard_agent.sim.gnss import GnssConfig, GnssEvent, GnssSim
from onboard_agent.sim.vehicle import VehicleSim
from protocol.geo import LocalFrame
from protocol.vehicle import DEFAULT_PROFILE, VehicleProfile

PHYSICS_DT = 0.025


@dataclass
class SimFaults:
    gnss: str = "fixed"  # fixed | float | outage
    obstacle_m: float | None = None  # radar distance to an obstacle ahead, None: nothing in range


@dataclass
class SimWorld:
    frame: LocalFrame
    seed: int = 0
    profile: VehicleProfile = DEFAULT_PROFILE
    gnss_config: GnssConfig = field(default_factory=GnssConfig)
    faults: SimFaults = field(default_factory=SimFaults)

    def __post_init__(self) -> None:
        self.params = VehicleParams.of(self.profile)
        self.cutter_offset = self.profile.cutter_offset_m
        self.vehicle = VehicleSim(params=self.params, cutter_offset=self.cutter_offset)
        self._rng = np.random.default_rng(self.seed)
        self._jitter_rng = np.random.default_rng([self.seed, 1])
        self._gnss = GnssSim(self.gnss_config, self.frame, self._rng)
        self._pending: deque[tuple[float, bytes]] = deque()
        self.t = 0.0
        self._next_epoch = 0.0

    def place(self, frame: LocalFrame, x: float, y: float, yaw: float) -> None:
        """Puts the vehicle at (x, y, yaw) of ``frame`` (the mower was brought to the field)."""
        if frame != self.frame:
            self.frame = frame
            self._gnss = GnssSim(self.gnss_config, frame, self._rng)
            self._pending.clear()
        self.vehicle.x, self.vehicle.y, self.vehicle.yaw = x, y, yaw
        self.vehicle.v = self.vehicle.steer = 0.0

    def position_wgs84(self) -> tuple[float, float]:
        return self.frame.to_wgs84(self.vehicle.x, self.vehicle.y)

    def advance(self, dt: float, steer: float, speed: float) -> bytes:
        """Moves time on by ``dt`` with these setpoints; returns the NMEA bytes delivered meanwhile."""
        out = bytearray()
        end = self.t + dt
        period = 1.0 / self.gnss_config.rate_hz
        while self.t < end - 1e-9:
            step = min(PHYSICS_DT, end - self.t)
            if self.t >= self._next_epoch - 1e-9:
                self._next_epoch += period
                data = self._gnss.measure(self.t, self.vehicle)
                jitter = self._gnss.config.latency_jitter_s
                delay = self.gnss_config.latency_s + (
                    self._jitter_rng.uniform(-jitter, jitter) if jitter else 0.0
                )
                self._pending.append((self.t + max(delay, 0.0), data))
            while self._pending and self._pending[0][0] <= self.t + 1e-9:
                out += self._pending.popleft()[1]
            self.vehicle.step(steer, speed, step)
            self.t += step
        return bytes(out)

    def set_gnss(self, state: str) -> None:
        """From now on the receiver reports ``fixed`` (RTK fixed), ``float`` or ``outage`` (no position)."""
        if state not in ("fixed", "float", "outage"):
            raise ValueError(f"gnss state must be fixed, float or outage, got {state!r}")
        self.faults.gnss = state
        events = () if state == "fixed" else (GnssEvent(self.t, math.inf, state),)
        self._gnss.config = replace(self._gnss.config, events=events)

    def inject(self, fault: SimFault) -> None:
        """From now on the vehicle or its receiver disagrees with the controller's model (see ``faults``)."""
        fault.apply(self.vehicle, self._gnss)

    def obstacle_distance(self) -> float | None:
        return self.faults.obstacle_m

    def distance_to(self, frame: LocalFrame, x: float, y: float) -> float:
        lon, lat = frame.to_wgs84(x, y)
        sx, sy = self.frame.to_local(lon, lat)
        return math.hypot(sx - self.vehicle.x, sy - self.vehicle.y)
