"""Tracker names (as used by ``mower-agent simulate --controller``) and their default construction."""

from __future__ import annotations

from collections.abc import Callable

from onboard_agent.control.base import Controller, VehicleParams
from onboard_agent.control.lqr import LqrDelayController
from onboard_agent.control.pure_pursuit import PurePursuitController
from onboard_agent.control.stanley import StanleyController
from onboard_agent.control.zhou import ZhouController


def _zhou(p: VehicleParams, dt: float) -> Controller:
    return ZhouController(theta_max=p.max_steer)


def _pure_pursuit(p: VehicleParams, dt: float) -> Controller:
    return PurePursuitController(wheelbase=p.wheelbase, max_steer=p.max_steer)


def _stanley(p: VehicleParams, dt: float) -> Controller:
    return StanleyController(wheelbase=p.wheelbase, max_steer=p.max_steer)


def _lqr(p: VehicleParams, dt: float) -> Controller:
    return LqrDelayController(
        wheelbase=p.wheelbase, max_steer=p.max_steer, steer_tau=p.steer_tau, control_dt=dt
    )


CONTROLLERS: dict[str, Callable[[VehicleParams, float], Controller]] = {
    "zhou": _zhou,
    "pure_pursuit": _pure_pursuit,
    "stanley": _stanley,
    "lqr": _lqr,
}
DEFAULT_CONTROLLER = "lqr"


def make_controller(name: str, params: VehicleParams | None = None, control_dt: float = 0.05) -> Controller:
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose from {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name](params or VehicleParams(), control_dt)
