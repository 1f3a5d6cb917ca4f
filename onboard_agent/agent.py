"""The onboard agent: mission executor, safety supervisor, motors and the remote monitoring link in one loop.

Every control period the loop reads the GNSS receiver's NMEA, asks the safety supervisor whether the mower
may drive and cut, steps the tracking stack along the mission's plan, turns the command into wheel speeds
and steering through the Ackermann kinematics (eqs. 1-3) and hands them to the drives, feeding the drives'
handshake watchdog. At the GPS rate it publishes telemetry; state changes and alerts go out as events.

Each tick reads: sense, supervise, choose, actuate, report. The same loop drives the real machine (NMEA
from a serial port or TCP, CAN drives, ARS408 radars) and a simulated one
(:class:`~onboard_agent.sim.world.SimWorld`) through one port (:mod:`onboard_agent.vehicle`), and it is
the :class:`~onboard_agent.link.AgentCore` that answers missions and commands. The accepted mission and how
far it got are kept on disk, so a restarted agent resumes where it stopped.
"""

from __future__ import annotations

import logging
import math
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shapely.geometry import LineString, Point, Polygon, shape

from onboard_agent.commands import ManualDrive, execute_command
from onboard_agent.control.base import VehicleParams
from onboard_agent.control.follower import Command as DriveCommand
from onboard_agent.control.offpath import PathWatch, braking_path
from onboard_agent.control.registry import make_controller
from onboard_agent.control.stack import TrackingStack
from onboard_agent.gps.receiver import GnssReceiver
from onboard_agent.kinematics import AckermannGeometry
from onboard_agent.motors import MotorInterface
from onboard_agent.plan import Plan, PlanError, plan_from_geojson, rear_axle_plan
from onboard_agent.plan_check import plan_refusals
from onboard_agent.power import PowerAlert, PowerSystem
from onboard_agent.safety import (
    BodyOutline,
    Decision,
    Reason,
    SafetyConfig,
    SafetyInputs,
    SafetySupervisor,
    braking_distance,
    deck_outline,
)
from onboard_agent.saved_state import SavedMission, read_state, state_file, write_state
from onboard_agent.vehicle import RealVehicle, SimVehicle, Vehicle
from protocol.geo import LocalFrame
from protocol.messages import (
    Command,
    Event,
    EventKind,
    MissionOrder,
    MissionState,
    Power,
    Reply,
    Status,
    Telemetry,
    plan_hash,
)
from protocol.vehicle import DEFAULT_PROFILE, VehicleProfile

log = logging.getLogger("mower.agent")

DECK_HALF_DEPTH_M = 0.3
WAY_BACK_START_TOLERANCE_M = 1.5
"""How far from a way back's first point the mower may stand when it gets it (it was planned from where
the mower stood a moment before; the tracking controller takes up the rest)."""
POWER_ALERT_HOLD_S = 5.0


# the alert a safety reason is announced as: both ways of losing the position are "fix_lost"
SAFETY_ALERT_CODES: dict[Reason, str] = {Reason.NO_RTK_FIX: "fix_lost", Reason.STALE_POSITION: "fix_lost"}


def alert_code(reason: Reason) -> str:
    return SAFETY_ALERT_CODES.get(reason, reason.value)


def alert_codes() -> frozenset[str]:
    """Every alert code the agent can raise: the safety supervisor's and the power system's."""
    return frozenset(alert_code(r) for r in Reason) | frozenset(a.value for a in PowerAlert)


@dataclass
class AgentConfig:
    mower_id: str
    vehicle: VehicleProfile = DEFAULT_PROFILE  # deck, steering, body outline, speeds (protocol.vehicle)
    controller: str = "lqr"
    speed_mps: float = 1.5
    control_hz: float = 20.0
    telemetry_hz: float = 5.0
    link_loss_policy: str = "halt"  # halt: stop when the backend is not heard; continue: mow on
    link_timeout_s: float = 3.0
    state_dir: Path | None = None
    home: tuple[float, float] = (8.5400, 47.3700)  # lon, lat where the mower waits without a mission
    radar: str = "required"
    """``required``: the mower halts while its radar is stale or missing; ``none``: it has no radar and
    drives without one (an explicit choice, reported in every telemetry message)."""
    battery_pct: float | None = None
    """The battery's state of charge at start (simulation); None: the power model's default."""
    antenna_height_m: float = 0.0
    """The GNSS antenna's height above the ground: with a receiver that reports roll and pitch (PASHR) each
    fix is tilt-compensated (:class:`~onboard_agent.control.stack.TrackingStack`); 0 turns it off."""
    manual_speed_mps: float = 1.0
    """The fastest a manual drive command (the operator's dead-man button) may move the mower, forward or in
    reverse; a faster one is refused with this limit named."""
    fix_stale_s: float = SafetyConfig.fix_stale_s
    """How long the position may go without a fresh RTK fix before the mower halts (the receiver's rate
    and its link decide what is safe; the default suits a 5 Hz receiver on a serial line)."""
    radar_timeout_s: float = 0.5
    """How long a radar may be silent before the mower halts as blind (with ``radar="required"``)."""
    body_outline: BodyOutline | None = None
    """The body in the vehicle frame (x forward from the rear axle, y left, metres), what the geofence keeps
    in the field and out of every exclusion zone; default :func:`default_body_outline`."""

    @property
    def cut_width_m(self) -> float:
        return self.vehicle.cut_width_m

    @property
    def min_turn_radius_m(self) -> float:
        return self.vehicle.min_turn_radius_m

    @property
    def cutter_offset_m(self) -> float:
        return self.vehicle.cutter_offset_m


def mission_body_outline(config: AgentConfig, order: MissionOrder) -> Polygon:
    """The outline the geofence keeps in the field and out of every zone during ``order``.

    An outline set in the config wins. Otherwise a mission whose plan the backend checked for this mower's
    own body (the order's ``vehicle`` has the same body) is watched with the whole body: the mower stops
    before any part of it would touch a zone. A plan checked for no body (made from numbers alone) keeps
    only the deck in the field, so only the deck is watched (:func:`default_body_outline`)."""
    if config.body_outline is not None:
        outline = config.body_outline
        return outline if isinstance(outline, Polygon) else Polygon(outline)
    checked = order.vehicle
    if checked is not None and config.vehicle.same_body(checked.footprint):
        return config.vehicle.body()
    return default_body_outline(config)


def default_body_outline(config: AgentConfig) -> Polygon:
    """The cutting deck as the planner keeps it in the field and out of every zone: a disc of half the
    cutting width around the cutter centre (``cutter_offset_m`` ahead of the rear axle).

    Not the whole machine: a plan made from numbers alone keeps only the deck in the field; a plan made for
    this mower's profile keeps its whole body (``config.vehicle.body()``) in the field and out of every zone.
    """
    return deck_outline(config.cutter_offset_m, config.cut_width_m)


class MissionRun:
    """An accepted mission: the plan from a segment on, its tracking stack, and where it got to."""

    def __init__(self, order: MissionOrder, config: AgentConfig, start_segment: int = 0) -> None:
        self.order = order
        self.frame = LocalFrame(*order.origin)
        full = plan_from_geojson(order.plan, local=True)
        if not 0 <= start_segment < len(full.segments):
            start_segment = 0
        self.full = full
        self.start_segment = start_segment
        plan = rear_axle_plan(
            Plan(segments=full.segments[start_segment:], frame=None, field=None, stats=full.stats),
            config.cutter_offset_m,
        )
        cutter_plan = Plan(segments=full.segments[start_segment:], frame=None, field=None, stats=full.stats)
        self.watch = PathWatch(cutter_plan, config.cutter_offset_m, wheelbase=config.vehicle.wheelbase_m)
        self.offset_m = sum(s.length for s in full.segments[:start_segment])
        self.total_m = full.length
        self.field = shape(order.field)
        self.body = mission_body_outline(config, order)
        # the hops between the parts of a multi-part field: the watched outline's reach round the cutter
        # along each, with the margin the boundary has (exactly that corridor is allowed out of the field)
        cutter = Point(config.cutter_offset_m, 0.0)
        reach = self.body.hausdorff_distance(cutter) + SafetyConfig.field_margin_m
        self.corridors = [
            LineString(s.points).buffer(reach) for s in full.segments[start_segment:] if s.leaves_field
        ]
        params = VehicleParams.of(config.vehicle)
        self.stack = TrackingStack(
            plan,
            make_controller(config.controller, params, 1.0 / config.control_hz),
            frame=self.frame,
            speed=min(order.speed_mps, config.speed_mps, config.vehicle.max_speed_mps),
            params=params,
            antenna_height=config.antenna_height_m,
        )
        self.state = MissionState.dispatched

    @property
    def segment(self) -> int:
        st = self.stack.status
        return self.start_segment + (st.segment if st else 0)

    @property
    def progress(self) -> float:
        st = self.stack.status
        done = self.offset_m + (st.progress_m if st else 0.0)
        return 1.0 if self.stack.done else min(1.0, done / self.total_m) if self.total_m > 0 else 1.0

    @property
    def cutting(self) -> bool:
        st = self.stack.status
        return bool(st and st.cutting)


@dataclass
class MowerAgent:
    """The agent core. ``io`` is the vehicle: a SimWorld, or the real receiver and drives."""

    config: AgentConfig
    motors: MotorInterface
    world: Any = None  # SimWorld in simulation
    nmea_source: Any = None  # a reader with .read() -> bytes on the real machine
    radar: Any = None  # a RadarDriver on the real machine (the simulated world has its own)
    # default: SimVehicle(world, radar) or RealVehicle(nmea_source, radar), made by __post_init__, so the
    # attribute is a Vehicle from then on
    vehicle: Vehicle = None  # type: ignore[assignment]  # None only until __post_init__ fills it in
    clock: Callable[[], float] = time.time
    publish_telemetry: Callable[[Telemetry], None] = lambda t: None
    publish_event: Callable[[Event], None] = lambda e: None
    link_age: Callable[[], float] = lambda: 0.0
    boot: str = field(default_factory=lambda: uuid.uuid4().hex[:12])

    def __post_init__(self) -> None:
        c = self.config
        self.lock = threading.RLock()
        self.profile = c.vehicle  # the one profile: its body() is the outline in the vehicle frame
        self.kin = AckermannGeometry.of(c.vehicle)
        # the geofence watches the body outline at the rear axle's pose (and along its braking arc)
        self.safety = SafetySupervisor(
            SafetyConfig(
                link_timeout_s=c.link_timeout_s,
                loop_period_s=1.0 / c.control_hz,
                fix_stale_s=c.fix_stale_s,
                radar_timeout_s=None if c.radar == "none" else c.radar_timeout_s,
            ),
            body_outline=c.body_outline if c.body_outline is not None else default_body_outline(c),
        )
        self.power = PowerSystem() if c.battery_pct is None else PowerSystem(battery_soc_pct=c.battery_pct)
        self.mission: MissionRun | None = None
        self.finished: MissionRun | None = None  # the last mission that ended, for status
        self.receiver = GnssReceiver(LocalFrame(*c.home))
        self.manual: ManualDrive | None = None
        self.recording: list[tuple[float, float]] | None = None
        self.deck_height_cm = 8.0
        self.t = 0.0  # agent time (seconds, simulated in simulation)
        self._seq = 0
        self._event_seq = 0
        self._next_telemetry = 0.0
        self._last_tick: float | None = None
        self._last_save = -math.inf
        self._decision = None
        self._command = DriveCommand(0.0, 0.0)
        self._resume_requested = False
        self._power_since: dict[Any, float] = {}
        self._power_reported: set[Any] = set()
        self.power.start_engine()
        if self.vehicle is None:
            self.vehicle = (
                SimVehicle(self.world, self.radar)
                if self.world is not None
                else RealVehicle(self.nmea_source, self.radar)
            )
        self.vehicle.start(self.motors)
        self._restore()

    # -- persistence (onboard_agent.saved_state) ---------------------------------------------------------
    @property
    def _state_file(self) -> Path | None:
        return state_file(self.config.state_dir, self.config.mower_id)

    def _save(self) -> None:
        m = self.mission
        saved = None if m is None else SavedMission(m.order, m.segment, m.state)
        write_state(self._state_file, saved, self.vehicle.saved_pose())

    def _restore(self) -> None:
        saved = read_state(self._state_file)
        if saved is None:
            return
        if saved.pose:
            self.vehicle.restore_pose(saved.pose, None)
        if saved.mission is None:
            return
        order = saved.mission.order
        try:
            run = MissionRun(order, self.config, start_segment=saved.mission.segment)
        except (PlanError, ValueError, KeyError) as exc:
            log.error("saved mission unusable (%s): starting without it", exc)
            return
        run.state = saved.mission.state
        self.mission = run
        self.safety.set_field(run.field, run.corridors, run.body)
        if saved.pose:
            self.vehicle.restore_pose(saved.pose, run.frame)
        log.info("resuming mission %s from segment %s (%s)", order.mission_id, run.segment, run.state)

    # -- AgentCore: missions, commands, status (called on the link's threads) ---------------------------
    def on_mission(self, order: MissionOrder) -> Reply:
        c = self.config
        if plan_hash(order.plan) != order.plan_hash:
            return Reply(accepted=False, reason="plan hash does not match its content (corrupted in transit)")
        # the plan is prepared before the loop's lock is taken: on a long plan that takes longer than the
        # drives' handshake timeout (0.2 s), and a loop kept waiting for it would have them quick-stop
        run: MissionRun | None = None
        problem: Exception | None = None
        try:
            run = MissionRun(order, c, order.start_segment)
        except (PlanError, ValueError, TypeError) as exc:
            problem = exc
        with self.lock:
            current = self.mission
            if current is not None and current.order.mission_id == order.mission_id:
                return Reply(accepted=True, reason="already accepted")
            if current is not None and current.state in (MissionState.running, MissionState.dispatched):
                return Reply(
                    accepted=False,
                    reason=f"busy with mission {current.order.mission_id} ({current.state.value}); "
                    "abort it first",
                )
            refusals = plan_refusals(c.vehicle, order)
            if refusals:
                return Reply(accepted=False, reason="; ".join(refusals))
            if run is None:
                return Reply(accepted=False, reason=f"plan cannot be driven: {problem}")
            if order.purpose == "way_back":
                away = self._away_from_start(run)
                if away is not None:
                    return Reply(accepted=False, reason=away)
            # the old mission is kept until here: only an accepted mission replaces it
            self.mission = run
            self.manual = None
            self.safety.set_field(run.field, run.corridors, run.body)
            if order.purpose == "mow":
                self._bring_to_start(run)
            self._save()
        self._event(EventKind.state, "accepted", f"mission {order.mission_id} accepted", run)
        return Reply(accepted=True)

    def _bring_to_start(self, run: MissionRun) -> None:
        """The mower is brought to the plan's start, its cutter on the first point (in simulation; a real
        mower is driven there by its operator)."""
        seg = run.full.segments[run.start_segment]
        (x0, y0), (x1, y1) = seg.points[0], seg.points[1]
        yaw = math.atan2(y1 - y0, x1 - x0) + (0.0 if seg.direction > 0 else math.pi)
        off = self.config.cutter_offset_m
        h = math.cos(yaw), math.sin(yaw)
        self.vehicle.bring_to(run.frame, float(x0) - off * h[0], float(y0) - off * h[1], yaw)

    def _away_from_start(self, run: MissionRun) -> str | None:
        """Why a way back cannot start here: it starts where the mower stood when it was planned, so a
        mower that has moved since (or has no position) refuses it. None: it stands at its start."""
        here = self.standing_pose()
        if here is None:
            return "no RTK-fixed position and heading to start the way back from"
        x, y = run.frame.to_local(here[0], here[1])
        x0, y0 = run.full.segments[0].points[0]
        off = math.hypot(x - float(x0), y - float(y0))
        if off > WAY_BACK_START_TOLERANCE_M:
            return f"the mower stands {off:.1f} m from where the way back starts; it has moved, ask again"
        return None

    def standing_pose(self) -> tuple[float, float, float] | None:
        """The cutter centre (lon, lat) and the body's yaw (rad, counter-clockwise from east) from an
        RTK-fixed position and a heading, or None: where a way back is planned from. The antenna is taken
        at the rear axle, as the tracking stack takes it."""
        m = self.mission
        pose = self._pose_local(m) if m is not None else None
        if m is not None and pose is not None:
            lon, lat = m.frame.to_wgs84(pose[0], pose[1])
            return lon, lat, pose[2]
        fix = self.receiver.fix
        if fix is None or fix.quality != 4 or not math.isfinite(fix.lat):
            return None
        heading = self.receiver.heading.yaw(self.t, 1)
        if heading is None:
            return None
        yaw, off = heading[0], self.config.cutter_offset_m
        lon, lat = LocalFrame(fix.lon, fix.lat).to_wgs84(off * math.cos(yaw), off * math.sin(yaw))
        return lon, lat, yaw

    def on_command(self, cmd: Command) -> Reply:
        with self.lock:
            reply = execute_command(self, cmd)
        log.info("command %s -> %s %s", cmd.command.value, reply.accepted, reply.reason)
        return reply

    def status(self) -> Status:
        with self.lock:
            m = self.mission or self.finished
            pose = self.standing_pose()
            return Status(
                mower_id=self.config.mower_id,
                boot=self.boot,
                t=self.clock(),
                mission_id=m.order.mission_id if m else None,
                mission_state=m.state if m else None,
                plan_hash=m.order.plan_hash if m else None,
                segment=m.segment if m else None,
                progress=m.progress if m else 0.0,
                safety=self._safety_text(),
                recording=self.recording is not None,
                vehicle=self.profile,
                home=self.config.home,
                cutter=pose[:2] if pose else None,
                heading_deg=(90.0 - math.degrees(pose[2])) % 360.0 if pose else None,
                estop=self.safety.estop_latched,
                moving=self.manual is not None
                or abs(sum(self.motors.status().wheel_speeds_mps[2:]) / 2) > 0.05,
            )

    # -- the loop ----------------------------------------------------------------------------------------
    def tick(self, dt: float) -> None:
        """One control period of ``dt`` seconds of agent time."""
        with self.lock:
            self._tick(dt)

    def _tick(self, dt: float) -> None:
        m = self.mission
        t = self._sense(dt, m)
        decision = self._supervise(t, m)
        cmd, cutting = self._choose(t, dt, m, decision)
        reading = self._actuate(t, cmd, cutting, decision)
        self._report(t, m, cutting, reading)

    def _sense(self, dt: float, m: MissionRun | None) -> float:
        """Time moves on by ``dt`` with last period's setpoints; what the receiver sent meanwhile is read."""
        data = self.vehicle.sense(dt, self.motors)
        self.t = t = self.t + dt
        if data:
            self.receiver.feed(data, t)
            if m is not None:
                m.stack.feed_nmea(data, t)
            self._record_boundary()
        return t

    def _supervise(self, t: float, m: MissionRun | None) -> Decision:
        """The safety supervisor's verdict on this period's inputs (and an operator's resume, if asked)."""
        c = self.config
        fix = self.receiver.fix
        link_age = self.link_age()
        running = m is not None and m.state == MissionState.running
        last_link: float | None
        if c.link_loss_policy != "halt" or not running:
            last_link = t  # an idle mower is not endangered by a silent backend
        else:
            last_link = t - link_age if math.isfinite(link_age) else None
        rear_pose = self._rear_pose(m)
        motor_status = self.motors.status()
        speed = (motor_status.wheel_speeds_mps[2] + motor_status.wheel_speeds_mps[3]) / 2.0
        ahead = path_error = None
        if m is not None and running and rear_pose:
            state = m.stack.pose(t)
            ahead = braking_path(m.stack.follower, state, braking_distance(speed, self.safety.config))
            path_error = m.watch.error(m.stack.follower, state, t)
        obstacle, last_radar = self._radar_reading(t, m)
        inputs = SafetyInputs(
            fix_quality=fix.quality if fix else 0,
            last_fix_time=fix.t if fix and fix.quality in (4, 5) else None,
            obstacle_distance_m=obstacle,
            last_radar_time=last_radar,
            last_link_time=last_link,
            last_loop_tick=self._last_tick if self._last_tick is not None else t,
            position=rear_pose[:2] if rear_pose and running else None,
            heading_rad=rear_pose[2] if rear_pose else None,
            speed_mps=speed,
            curvature=math.tan(motor_status.steering_rad) / self.kin.wheelbase,
            path_error=path_error,
            braking_path=ahead,
            drive_faults=tuple(motor_status.faults),
        )
        decision = self.safety.update(t, inputs)
        if self._resume_requested:
            self._resume_requested = False
            remaining = self.safety.resume()
            decision = self.safety.update(t, inputs)
            if remaining:
                log.info("resumed; still halted by %s", ", ".join(r.value for r in remaining))
        self._last_tick = t
        self._announce_safety(decision, m)
        return decision

    def _choose(
        self, t: float, dt: float, m: MissionRun | None, decision: Decision
    ) -> tuple[DriveCommand, bool]:
        """What to drive: the mission's tracking stack, or a manual drive; and whether to cut."""
        cmd = DriveCommand(self._command.steer, 0.0)
        cutting = False
        if m is not None and m.state == MissionState.dispatched:
            self._set_state(m, MissionState.running, "started")
        if m is not None and m.state == MissionState.running and decision.autonomy_allowed:
            cmd = m.stack.step(t, dt)
            cutting = m.cutting and decision.blade_allowed and self.power.reading().blade_available
            cutting = cutting and m.order.purpose == "mow"  # the cutter stays off on a way back
            if m.stack.done:
                self._set_state(m, MissionState.completed, self._completion(m))
                self.finished, self.mission = m, None
                self.safety.set_field(None)
                self._save()
        elif m is not None:
            m.stack.estimator.command(t, cmd.steer, 0.0)
        if self.manual is not None:
            blocked = decision.emergency or Reason.OBSTACLE in decision.reasons
            if t <= self.manual.until and not blocked:
                cmd = DriveCommand(self.manual.steer, self.manual.speed)
            else:
                self.manual = None
        self._command = cmd
        return cmd, cutting

    def _completion(self, m: MissionRun) -> str:
        """Why the mission ended: its plan completed; after a way back, how near the target it stands."""
        if m.order.purpose != "way_back":
            return "plan completed"
        pose = self._pose_local(m)
        end = m.full.segments[-1].points[-1]
        if pose is None:
            return "way back driven to its end"
        off = math.hypot(pose[0] - float(end[0]), pose[1] - float(end[1]))
        return f"arrived: standing {off:.2f} m from the target"

    def _actuate(self, t: float, cmd: DriveCommand, cutting: bool, decision: Decision):
        """The drives: Ackermann geometry of eqs. (1)-(3), limited by the supervisor; the handshake; power."""
        if decision.emergency:
            self.motors.quick_stop()
        elif decision.halted and self.manual is None:
            self.motors.stop()
        else:
            limit = self.profile.max_steer_rad
            steer = max(-limit, min(limit, cmd.steer))
            w = self.kin.wheels(cmd.speed, steer)
            speeds = decision.limit_wheel_speeds(
                (w.speed_front_left, w.speed_front_right, w.speed_rear_left, w.speed_rear_right)
            )
            self.motors.set_steering_angle(steer)
            self.motors.set_wheel_speeds(speeds)
            self.motors.set_blade(cutting)
        self.motors.heartbeat(t)
        if hasattr(self.motors, "check"):
            self.motors.check(t)
        self.power.set_load(traction_w=abs(cmd.speed) * 1500.0, blade_on=cutting)
        reading = self.power.update(t)
        self._power_alerts(reading)
        return reading

    def _report(self, t: float, m: MissionRun | None, cutting: bool, reading) -> None:
        """Telemetry at the GPS rate, the state on disk every 2 s."""
        if t + 1e-9 >= self._next_telemetry:
            self._next_telemetry = t + 1.0 / self.config.telemetry_hz
            self._send_telemetry(t, m if self.mission is not None else self.finished, cutting, reading)
        if t - self._last_save >= 2.0 and self.mission is not None:
            self._last_save = t
            self._save()

    @property
    def radar_source(self) -> str:
        """What watches for obstacles: ``ars408``, ``sim``, ``none`` (left out by setting) or ``missing``."""
        return "none" if self.config.radar == "none" else self.vehicle.radar_source

    def _radar_reading(self, t: float, m: MissionRun | None) -> tuple[float | None, float | None]:
        """Nearest obstacle in the corridor of travel and the time of the radar's last scan (agent clock)."""
        if m is not None and m.state == MissionState.running:
            direction = m.stack.follower.path.direction
        else:
            direction = -1 if self.manual is not None and self.manual.speed < 0 else 1
        return self.vehicle.radar(t, direction)

    def _rear_pose(self, m: MissionRun | None) -> tuple[float, float, float] | None:
        """Rear axle centre and yaw in the mission frame, from the estimator."""
        if m is None or not m.stack.estimator.valid:
            return None
        s = m.stack.pose(self.t)
        return s.x, s.y, s.yaw

    def _pose_local(self, m: MissionRun | None) -> tuple[float, float, float] | None:
        """Cutter centre and yaw in the mission frame, from the estimator."""
        if m is None or not m.stack.estimator.valid:
            return None
        s = m.stack.pose(self.t)
        off = self.config.cutter_offset_m
        return s.x + off * math.cos(s.yaw), s.y + off * math.sin(s.yaw), s.yaw

    def _record_boundary(self) -> None:
        fix = self.receiver.fix
        if self.recording is None or fix is None or fix.quality != 4:
            return
        p = (fix.lon, fix.lat)
        if not self.recording or self.recording[-1] != p:
            self.recording.append(p)

    def _send_telemetry(self, t: float, m: MissionRun | None, cutting: bool, reading) -> None:
        fix = self.receiver.fix
        mission = self.mission
        pose = self._pose_local(mission) if mission is not None else None
        x: float | None
        y: float | None
        yaw: float | None
        if mission is not None and pose is not None:
            lon, lat = mission.frame.to_wgs84(pose[0], pose[1])
            x, y, yaw = pose
        elif fix is not None and fix.quality in (4, 5) and math.isfinite(fix.lat):
            lon, lat, x, y = fix.lon, fix.lat, None, None
            heading = self.receiver.heading.yaw(t, 1)
            yaw = heading[0] if heading is not None else None
        elif (wgs84 := self.vehicle.position_wgs84()) is not None:
            lon, lat = wgs84
            x = y = yaw = None
        else:
            return
        status = self.motors.status()
        speed = (status.wheel_speeds_mps[2] + status.wheel_speeds_mps[3]) / 2.0
        st = m.stack.status if m is not None else None
        tel = Telemetry(
            mower_id=self.config.mower_id,
            boot=self.boot,
            seq=self._seq,
            t=self.clock(),
            lon=lon,
            lat=lat,
            x=x,
            y=y,
            heading_deg=(90.0 - math.degrees(yaw)) % 360.0 if yaw is not None else 0.0,
            speed_mps=speed,
            steering_deg=math.degrees(status.steering_rad),
            fix_quality=fix.quality if fix else 0,
            deck_height_cm=status.deck_height_cm,
            blade_on=status.blade_on,
            cutting=cutting,
            power=Power(
                engine_on=reading.engine_on,
                engine_rpm=reading.engine_rpm,
                fuel_pct=reading.fuel_pct,
                generator_on=reading.generator_on,
                battery_pct=reading.battery_soc_pct,
                battery_v=reading.battery_v,
            ),
            mission_id=m.order.mission_id if m else None,
            mission_state=m.state if m else None,
            progress=m.progress if m else 0.0,
            segment=m.segment if m else None,
            cross_track_m=st.cross_track_m if st else None,
            cut_width_m=self.config.cut_width_m,
            safety=self._safety_text(),
            radar=self.radar_source,
        )
        self._seq += 1
        self.publish_telemetry(tel)

    def _safety_text(self) -> str | None:
        d = self._decision
        return None if d is None or not d.findings else d.message

    # -- events ------------------------------------------------------------------------------------------
    def _event(self, kind: EventKind, code: str, message: str, m: MissionRun | None) -> None:
        self._event_seq += 1
        self.publish_event(
            Event(
                mower_id=self.config.mower_id,
                boot=self.boot,
                seq=self._event_seq,
                t=self.clock(),
                kind=kind,
                code=code,
                message=message[:1000],
                mission_id=m.order.mission_id if m else None,
                mission_state=m.state if m and kind == EventKind.state else None,
                progress=m.progress if m else None,
            )
        )

    def _set_state(self, m: MissionRun, state: MissionState, why: str) -> None:
        if m.state == state:
            return
        m.state = state
        log.info("mission %s: %s (%s)", m.order.mission_id, state.value, why)
        self._event(EventKind.state, state.value, why, m)

    def _announce_safety(self, decision, m: MissionRun | None) -> None:
        """Alerts for what halts or slows a mission; an idle mower waiting for its first fix alarms nobody."""
        self._decision = decision
        if m is None or m.state not in (MissionState.running, MissionState.paused):
            return
        for reason in decision.raised:
            f = next((f for f in decision.findings if f.reason == reason), None)
            self._event(EventKind.alert, alert_code(reason), f.message if f else reason.value, m)
        for reason in decision.cleared:
            self._event(EventKind.alert_cleared, reason.value, f"{reason.value} cleared", m)

    def _power_alerts(self, reading) -> None:
        seen: frozenset[PowerAlert] = getattr(self, "_power_seen", frozenset())
        now = frozenset(reading.alerts)
        text = dict(zip(reading.alerts, reading.messages, strict=False))  # one message per alert, in order
        for alert in now - seen:
            self._event(EventKind.alert, alert.value, text.get(alert, alert.value), self.mission)
        self._power_seen = now
