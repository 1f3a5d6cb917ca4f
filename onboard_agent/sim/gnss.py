"""A GPS-RTK rover receiver with a dual-antenna heading, emitting NMEA (GGA, GST, HDT, RMC, VTG).

Position error = white noise (``noise_m`` per axis) + a slow drift, a first-order Gauss-Markov process per
axis with RMS ``drift_m`` and correlation time ``drift_tau_s``:

    b[k+1] = phi b[k] + sqrt(1 - phi^2) drift_m w[k],   phi = exp(-T / drift_tau_s),  w ~ N(0, 1)

Fix quality is 4 (RTK fixed) except inside scheduled events: ``"float"`` (quality 5, larger noise) or
``"outage"`` (a GGA without position, quality 0, and no heading). Deterministic for a given numpy Generator.
The sentences of one epoch are delivered together, ``latency_s`` after the measurement (plus or minus up to
``latency_jitter_s``, drawn uniformly per epoch by whoever delivers them: the runner, the world).

Two ways the receiver disagrees with what the controller assumes, 0 by default:

- ``lever_arm_m`` and ``slope_deg``: the antenna sits ``lever_arm_m`` above the ground point the agent takes
  it for, and the field slopes by ``slope_deg`` downhill towards the yaw ``downhill_deg`` (east = 0,
  counter-clockwise; default south). The mower rolls and pitches with the ground, so the antenna is
  displaced horizontally by ``lever_arm_m * sin(slope)`` downhill: a sideways error on a swath across the
  slope (the roll), whose sign flips with the direction of travel. With ``attitude`` the receiver also
  reports the mower's roll and pitch (an IMU, PASHR), from which an agent that knows its antenna height
  takes the displacement back out (tilt compensation, ``TrackingStack(antenna_height=...)``).
- ``wrong_fix_m``: an RTK solution that reports quality 4 ("fixed") and is this far off, to the north (a
  wrong integer ambiguity fix).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from onboard_agent.gps.heading import true_heading_from_yaw
from onboard_agent.sim import nmea_emit
from onboard_agent.sim.vehicle import VehicleSim
from protocol.geo import LocalFrame


@dataclass(frozen=True)
class GnssEvent:
    start_s: float
    end_s: float
    kind: str  # "float" | "outage"


@dataclass(frozen=True)
class GnssConfig:
    rate_hz: float = 5.0
    latency_s: float = 0.1
    noise_m: float = 0.01
    drift_m: float = 0.01
    drift_tau_s: float = 60.0
    heading_noise_deg: float = 0.3
    dual_antenna: bool = True
    float_noise_m: float = 0.10
    antenna_offset: float = 0.0  # antenna ahead of the rear axle centre (m)
    aux_every: int = 5  # RMC, VTG and GST once every N epochs (every epoch without a dual antenna)
    events: tuple[GnssEvent, ...] = ()
    utc_start_s: float = 10 * 3600.0
    latency_jitter_s: float = 0.0
    lever_arm_m: float = 0.0
    slope_deg: float = 0.0
    downhill_deg: float = -90.0
    wrong_fix_m: float = 0.0
    attitude: bool = False  # the receiver has an IMU and reports roll and pitch (PASHR) every epoch
    attitude_noise_deg: float = 0.05


def ground_attitude(yaw: float, slope_deg: float, downhill: float) -> tuple[float, float]:
    """(roll, pitch) in rad of a mower standing on the slope with heading ``yaw``: the tilt of its up axis
    (the ground's normal, ``sin(slope)`` towards ``downhill`` horizontally) split along its right side
    (roll, right side down positive) and its bow (pitch, bow up positive)."""
    tilt = math.sin(math.radians(slope_deg))
    along = math.cos(downhill - yaw)  # downhill . forward
    right = math.sin(downhill - yaw) * -1.0  # downhill . right, right = (sin yaw, -cos yaw)
    return math.asin(tilt * right), math.asin(-tilt * along)


class GnssSim:
    def __init__(self, config: GnssConfig, frame: LocalFrame, rng: np.random.Generator) -> None:
        self.config = config
        self.frame = frame
        self.rng = rng
        self.period = 1.0 / config.rate_hz
        self._phi = math.exp(-self.period / config.drift_tau_s) if config.drift_tau_s > 0 else 0.0
        self._bias = rng.normal(0.0, config.drift_m, 2) if config.drift_m > 0 else np.zeros(2)
        self._epoch = 0

    def _state(self, t: float) -> str:
        for ev in self.config.events:
            if ev.start_s <= t < ev.end_s:
                return ev.kind
        return "fixed"

    def measure(self, t: float, vehicle: VehicleSim) -> bytes:
        """The NMEA sentences of the epoch measured at simulation time ``t``."""
        c = self.config
        self._epoch += 1
        w = self.rng.standard_normal(5)
        self._bias = self._phi * self._bias + math.sqrt(1.0 - self._phi**2) * c.drift_m * w[:2]
        utc = c.utc_start_s + t
        state = self._state(t)
        if state == "outage":
            return nmea_emit.gga(utc, math.nan, math.nan, 0)
        noise = c.float_noise_m if state == "float" else c.noise_m
        tilt = c.lever_arm_m * math.sin(math.radians(c.slope_deg))
        downhill = math.radians(c.downhill_deg)
        ax = vehicle.x + c.antenna_offset * math.cos(vehicle.yaw) + self._bias[0] + noise * w[2]
        ay = vehicle.y + c.antenna_offset * math.sin(vehicle.yaw) + self._bias[1] + noise * w[3]
        ax += tilt * math.cos(downhill)
        ay += tilt * math.sin(downhill) + (c.wrong_fix_m if state == "fixed" else 0.0)
        lon, lat = self.frame.to_wgs84(ax, ay)
        out = [nmea_emit.gga(utc, lat, lon, 5 if state == "float" else 4)]
        if c.dual_antenna:
            heading = true_heading_from_yaw(vehicle.yaw) + c.heading_noise_deg * w[4]
            out.append(nmea_emit.hdt(heading))
        if c.attitude:
            roll, pitch = ground_attitude(vehicle.yaw, c.slope_deg, downhill)
            tilt_noise = self.rng.standard_normal(2) * c.attitude_noise_deg
            heading = true_heading_from_yaw(vehicle.yaw)
            roll_deg, pitch_deg = math.degrees(roll) + tilt_noise[0], math.degrees(pitch) + tilt_noise[1]
            out.append(nmea_emit.pashr(utc, heading, roll_deg, pitch_deg))
        if not c.dual_antenna or self._epoch % c.aux_every == 0:
            travel = vehicle.yaw if vehicle.v >= 0 else vehicle.yaw + math.pi
            cog = true_heading_from_yaw(travel) + c.heading_noise_deg * w[4]
            out.append(nmea_emit.rmc(utc, lat, lon, vehicle.v, cog))
            out.append(nmea_emit.vtg(vehicle.v, cog))
            out.append(nmea_emit.gst(utc, math.hypot(noise, c.drift_m)))
        return b"".join(out)
