"""Running the onboard stack against the simulated vehicle and GNSS, faster than real time.

Each physics step (``physics_dt``) the vehicle integrates; every GNSS period the receiver simulator measures
and queues an epoch of NMEA that is delivered ``latency_s`` later to the agent's real parsing path
(:class:`GnssReceiver`); every control period the agent estimates its pose (dead reckoning from the last fix,
over the latency too for a delay-aware tracker), gates autonomy on RTK fixed, and the path follower commands
steering and speed. Ground truth (the cutter centre and its cross-track error against the plan, that is the
cutter's own path, not the rear-axle path the tracker follows) is sampled at ``track_hz``.

The vehicle and the receiver may disagree with the controller's model (``faults``, see
:mod:`onboard_agent.sim.faults`). The safety supervisor watches the run as it watches a mission: the cutter
off the plan (``off_path``) and, given a ``field``, the body outline against the geofence. A halt ends the
run (nobody is there to resume it): ``halted_reason`` says why.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry.base import BaseGeometry

from onboard_agent.control.base import Controller, VehicleParams
from onboard_agent.control.follower import Command
from onboard_agent.control.offpath import PathWatch, braking_path
from onboard_agent.control.path import LegPath
from onboard_agent.control.stack import TrackingStack
from onboard_agent.plan import Plan, rear_axle_plan
from onboard_agent.safety import (
    BodyOutline,
    SafetyConfig,
    SafetyInputs,
    SafetySupervisor,
    braking_distance,
)
from onboard_agent.sim.faults import FaultSchedule, SimFault
from onboard_agent.sim.gnss import GnssConfig, GnssSim
from onboard_agent.sim.vehicle import VehicleSim
from protocol.geo import LocalFrame
from protocol.vehicle import DEFAULT_PROFILE

# frame used to emit NMEA for plans given in local metres (any place works; the agent converts back)
DEFAULT_ORIGIN = (8.5400, 47.3700)


@dataclass
class SimConfig:
    speed: float = 1.5
    physics_dt: float = 0.025  # control (20 Hz), GNSS (5 Hz) and track (10 Hz) periods are multiples
    control_dt: float = 0.05
    track_hz: float = 10.0
    seed: int = 0
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    gnss: GnssConfig = field(default_factory=GnssConfig)
    start_pose: tuple[float, float, float] | None = None  # rear axle x, y, yaw; default: on the plan start
    cutter_offset: float = DEFAULT_PROFILE.cutter_offset_m
    antenna_height: float = 0.0  # what the agent is told its antenna's height is (tilt compensation)
    fix_gain: float | None = None  # estimator's blend of each fix; default: the tracker's own setting
    max_time_s: float | None = None  # default: generous bound from the plan length
    faults: tuple[SimFault, ...] = ()
    safety: SafetyConfig | None = field(default_factory=lambda: SafetyConfig(radar_timeout_s=None))
    """What the supervisor watches the run with; ``None``: no supervision."""
    geofence_field: BaseGeometry | None = None  # the field the geofence keeps the body in (local metres)
    body_outline: BodyOutline | None = None  # vehicle frame; default: the safety config's rectangle


@dataclass
class SimRun:
    """Ground-truth samples of a run (arrays of equal length) and run figures."""

    t: np.ndarray
    xy: np.ndarray  # cutter centre (true)
    rear_xy: np.ndarray  # rear axle centre (true)
    e: np.ndarray  # true cross-track error of the cutter centre (left of travel positive)
    segment: np.ndarray  # plan segment index being driven
    direction: np.ndarray
    since_cusp: np.ndarray  # time since the start or the last cusp (s)
    dist: np.ndarray  # distance travelled by the rear axle (m)
    autonomous: np.ndarray  # gate open
    duration_s: float
    wall_s: float
    completed: bool
    cusps: int
    rejected_nmea: int
    halted_reason: str | None = None  # why the supervisor stopped the run; None if it was not stopped
    halted_message: str | None = None


def initial_pose(plan: Plan) -> tuple[float, float, float]:
    seg = plan.segments[0]
    (x0, y0), (x1, y1) = seg.points[0], seg.points[1]
    heading = math.atan2(y1 - y0, x1 - x0)
    return float(x0), float(y0), heading if seg.direction > 0 else heading + math.pi


def simulate(plan: Plan, controller: Controller, config: SimConfig | None = None) -> SimRun:
    cfg = config or SimConfig()
    frame = plan.frame or LocalFrame(*DEFAULT_ORIGIN)
    rng = np.random.default_rng(cfg.seed)
    driven = rear_axle_plan(plan, cfg.cutter_offset)  # the cutter drives the plan; the rear axle this
    x, y, yaw = cfg.start_pose or initial_pose(driven)
    veh = VehicleSim(x=x, y=y, yaw=yaw, params=cfg.vehicle, cutter_offset=cfg.cutter_offset)
    gnss = GnssSim(cfg.gnss, frame, rng)
    stack = _tracking_stack(driven, controller, frame, cfg)
    follower = stack.follower
    schedule = FaultSchedule(sorted(cfg.faults, key=lambda f: f.at_s))
    nmea = _NmeaLink(gnss, cfg.gnss.latency_s, cfg.seed)
    watch = PathWatch(plan, cfg.cutter_offset, wheelbase=cfg.vehicle.wheelbase)
    supervisor = (
        None
        if cfg.safety is None
        else SafetySupervisor(cfg.safety, field_polygon=cfg.geofence_field, body_outline=cfg.body_outline)
    )
    halted: tuple[str, str] | None = None
    truth = _Truth(plan)

    n_ctrl = max(1, round(cfg.control_dt / cfg.physics_dt))
    n_gnss = max(1, round(1.0 / (cfg.gnss.rate_hz * cfg.physics_dt)))
    n_track = max(1, round(1.0 / (cfg.track_hz * cfg.physics_dt)))
    max_time = cfg.max_time_s or (120.0 + 3.0 * follower.plan_length / cfg.speed + 30.0 * len(follower.paths))
    n_max = int(max_time / cfg.physics_dt)

    cmd = Command(0.0, 0.0)
    cusp_t = 0.0
    cusps = 0
    dist = 0.0
    last_rx, last_ry = veh.x, veh.y
    wall0 = time.perf_counter()
    step = 0
    for step in range(n_max):
        t = step * cfg.physics_dt
        schedule.due(t, veh, gnss)
        if step % n_gnss == 0:
            nmea.measure(t, veh)
        nmea.deliver(t, stack)
        if step % n_ctrl == 0:
            if halted is None:
                cmd = stack.step(t, cfg.control_dt)
                if supervisor is not None:
                    halted = _supervise(supervisor, stack, watch, t)
            else:
                cmd = Command(cmd.steer, 0.0)
            if follower.cusps != cusps:
                cusps, cusp_t = follower.cusps, t
            if (follower.done or halted is not None) and abs(veh.v) < 1e-3:
                break
        if step % n_track == 0:
            truth.sample(t, veh, stack, t - cusp_t, dist)
        veh.step(cmd.steer, cmd.speed, cfg.physics_dt)
        dist += math.hypot(veh.x - last_rx, veh.y - last_ry)
        last_rx, last_ry = veh.x, veh.y
    wall = time.perf_counter() - wall0
    rec = truth.rec
    return SimRun(
        t=np.asarray(rec["t"]),
        xy=np.column_stack([rec["x"], rec["y"]]),
        rear_xy=np.column_stack([rec["rx"], rec["ry"]]),
        e=np.asarray(rec["e"]),
        segment=np.asarray(rec["seg"], dtype=int),
        direction=np.asarray(rec["dir"], dtype=int),
        since_cusp=np.asarray(rec["since"]),
        dist=np.asarray(rec["d"]),
        autonomous=np.asarray(rec["auto"], dtype=bool),
        duration_s=(step + 1) * cfg.physics_dt,
        wall_s=wall,
        completed=follower.done,
        cusps=follower.cusps,
        rejected_nmea=stack.receiver.rejected,
        halted_reason=halted[0] if halted else None,
        halted_message=halted[1] if halted else None,
    )


def _tracking_stack(driven: Plan, controller: Controller, frame: LocalFrame, cfg: SimConfig) -> TrackingStack:
    """The agent's tracking stack for the rear-axle plan ``driven``, told what the run's config says."""
    return TrackingStack(
        driven,
        controller,
        frame=frame,
        speed=cfg.speed,
        params=cfg.vehicle,
        latency_s=cfg.gnss.latency_s,
        antenna_offset=cfg.gnss.antenna_offset,
        antenna_height=cfg.antenna_height,
        fix_gain=cfg.fix_gain,
        gnss_rate_hz=cfg.gnss.rate_hz,
    )


class _NmeaLink:
    """The receiver's NMEA on its way to the agent: an epoch measured every GNSS period arrives
    ``latency_s`` later, give or take the receiver's present latency jitter."""

    def __init__(self, gnss: GnssSim, latency_s: float, seed: int) -> None:
        self.gnss = gnss
        self.latency_s = latency_s
        self.rng = np.random.default_rng([seed, 1])  # its own stream: the noise stays that of the seed
        self.pending: deque[tuple[float, bytes]] = deque()

    def measure(self, t: float, veh: VehicleSim) -> None:
        jitter = self.gnss.config.latency_jitter_s
        delay = self.latency_s + (self.rng.uniform(-jitter, jitter) if jitter > 0 else 0.0)
        self.pending.append((t + max(delay, 0.0), self.gnss.measure(t, veh)))

    def deliver(self, t: float, stack: TrackingStack) -> None:
        """What has arrived by ``t`` goes to the agent's receiver."""
        while self.pending and self.pending[0][0] <= t + 1e-9:
            stack.feed_nmea(self.pending.popleft()[1], t)


class _Truth:
    """Ground truth sampled every track period: the cutter centre and its true cross-track error
    against the plan (same legs as the driven plan, in cutter coordinates), the rear axle, and what the
    tracker was doing."""

    KEYS = ("t", "x", "y", "rx", "ry", "e", "seg", "dir", "since", "d", "auto")

    def __init__(self, plan: Plan) -> None:
        self.paths = [LegPath(leg) for leg in plan.legs()]
        self.hint: int | None = None
        self.leg = -1
        self.rec: dict[str, list] = {k: [] for k in self.KEYS}

    def sample(self, t: float, veh: VehicleSim, stack: TrackingStack, since_cusp: float, dist: float) -> None:
        follower = stack.follower
        if follower.leg != self.leg:
            self.leg, self.hint = follower.leg, 0 if follower.leg > 0 else None
        cx, cy = veh.cutter()
        truth = self.paths[follower.leg]
        p = truth.project(cx, cy, self.hint)  # true cross-track: the cutter against the plan
        self.hint = p.edge
        row = (
            t,
            cx,
            cy,
            veh.x,
            veh.y,
            p.e,
            truth.segment_of_edge(p.edge),
            follower.path.direction,
            since_cusp,
            dist,
            stack.autonomous(t),
        )
        for key, value in zip(self.KEYS, row, strict=True):
            self.rec[key].append(value)


def _supervise(
    supervisor: SafetySupervisor, stack: TrackingStack, watch: PathWatch, t: float
) -> tuple[str, str] | None:
    """One supervised control period: the path error and (with a field) the geofence; the halt, if any."""
    if not stack.estimator.valid:
        return None
    state = stack.pose(t)
    inputs = SafetyInputs(
        fix_quality=supervisor.config.required_fix_quality,  # the stack's own gate handles the fix
        last_fix_time=t,
        last_link_time=t,
        last_loop_tick=t,
        position=(state.x, state.y),
        heading_rad=state.yaw,
        speed_mps=stack.command.speed,
        curvature=math.tan(state.steer) / stack.params.wheelbase,
        path_error=watch.error(stack.follower, state, t) if stack.autonomous(t) else None,
        braking_path=braking_path(
            stack.follower, state, braking_distance(stack.command.speed, supervisor.config)
        ),
    )
    decision = supervisor.update(t, inputs)
    if not decision.halted:
        return None
    first = decision.findings[0]
    return first.reason.value, first.message
