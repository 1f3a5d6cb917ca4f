"""Ways the simulated mower disagrees with the controller's model, switched on at a time: ``KIND:ARG@T``.

``mower-agent simulate --fault steering_bias:3@60`` puts a 3 degree steering bias on the vehicle from 60 s
on. A fault from ``@0`` (or with no ``@T``) is a mismatch for the whole run. The kinds:

==================  ======================================================================================
kind:ARG            what changes from time T on
==================  ======================================================================================
steering_bias:DEG   the wheels stand DEG off the commanded angle (left positive)
steering_backlash:DEG  play of DEG in the steering linkage
slip:FRACTION       longitudinal wheel slip: ground speed is (1 - FRACTION) of the wheel speed
lateral_slip:FRACTION  the body slides to its right at FRACTION of its speed
latency_jitter:S    each GNSS epoch arrives up to S seconds earlier or later than the nominal latency
lever_arm:M         the antenna is M above the ground point (with ``slope``: displaced downhill)
slope:DEG           the field slopes DEG downhill to the south (with ``lever_arm``: the antenna rolls)
wrong_fix:M         the receiver reports RTK fixed and is M off to the north
==================  ======================================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from onboard_agent.sim.gnss import GnssSim
from onboard_agent.sim.vehicle import VehicleSim

KINDS = (
    "steering_bias",
    "steering_backlash",
    "slip",
    "lateral_slip",
    "latency_jitter",
    "lever_arm",
    "slope",
    "wrong_fix",
)
LIMITS = {
    "steering_bias": (-30.0, 30.0),
    "steering_backlash": (0.0, 30.0),
    "slip": (0.0, 0.9),
    "lateral_slip": (-0.5, 0.5),
    "latency_jitter": (0.0, 0.5),
    "lever_arm": (0.0, 5.0),
    "slope": (0.0, 45.0),
    "wrong_fix": (-100.0, 100.0),
}


@dataclass(frozen=True)
class SimFault:
    kind: str
    value: float
    at_s: float = 0.0

    def apply(self, vehicle: VehicleSim, gnss: GnssSim) -> None:
        """Switches the fault on in the vehicle or the receiver."""
        k, v = self.kind, self.value
        if k == "steering_bias":
            vehicle.steer_bias = math.radians(v)
        elif k == "steering_backlash":
            vehicle.backlash = math.radians(v)
        elif k == "slip":
            vehicle.slip_long = v
        elif k == "lateral_slip":
            vehicle.slip_lat = v
        else:
            field = {
                "latency_jitter": "latency_jitter_s",
                "lever_arm": "lever_arm_m",
                "slope": "slope_deg",
                "wrong_fix": "wrong_fix_m",
            }[k]
            changes: dict[str, Any] = {field: v}  # each of these GnssConfig fields is a float
            gnss.config = replace(gnss.config, **changes)


def parse_fault(text: str) -> SimFault:
    """``KIND:ARG@T`` (``@T`` optional, seconds); a ValueError says what is wrong."""
    spec, _, at = text.partition("@")
    kind, sep, arg = spec.partition(":")
    if kind not in KINDS:
        raise ValueError(f"--fault {text!r}: unknown kind {kind!r}; kinds: {', '.join(KINDS)}")
    try:
        value = float(arg) if sep else math.nan
        at_s = float(at) if at else 0.0
    except ValueError:
        raise ValueError(f"--fault {text!r}: expected KIND:NUMBER@SECONDS") from None
    lo, hi = LIMITS[kind]
    if not lo <= value <= hi:
        raise ValueError(f"--fault {text!r}: {kind} takes a number from {lo:g} to {hi:g}")
    if not (math.isfinite(at_s) and at_s >= 0):
        raise ValueError(f"--fault {text!r}: the time after @ must be a non-negative number of seconds")
    return SimFault(kind, value, at_s)


@dataclass
class FaultSchedule:
    """Faults waiting for their time; :meth:`due` switches on those whose time has come."""

    pending: list[SimFault]

    def due(self, t: float, vehicle: VehicleSim, gnss: GnssSim) -> list[SimFault]:
        fired = [f for f in self.pending if f.at_s <= t + 1e-9]
        for f in fired:
            f.apply(vehicle, gnss)
        self.pending = [f for f in self.pending if f not in fired]
        return fired
