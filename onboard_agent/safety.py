"""The safety supervisor: decides, every control cycle, whether the mower may drive and cut.

A pure class driven by a clock you pass in: ``SafetySupervisor.update(now, inputs) -> Decision``. It reads no
clock, starts no thread and touches no hardware; the agent's main loop applies the decision to the motors
in the same cycle::

    decision = supervisor.update(now, inputs)
    if decision.emergency:
        motors.quick_stop()
    elif decision.halted:
        motors.stop()
    else:
        motors.set_wheel_speeds(decision.limit_wheel_speeds(speeds))
        motors.set_blade(blade_wanted and decision.blade_allowed)
    motors.heartbeat(now)

Because the decision is computed in the same call that sees the fault, the stop is commanded in the same
control cycle: the time from a fault to the stop command is at most one control period (tested).

What it watches (the seed paper, section II: GPS-RTK for centimetre navigation, radar for obstacles, the
remote monitoring link, and the handshake interface that detects a crashed controller):

==============  ============================================================  =======  ===============
reason          condition (defaults in :class:`SafetyConfig`)                 action   cleared by
==============  ============================================================  =======  ===============
EMERGENCY_STOP  the e-stop input is set, or ``emergency_stop()`` was called    halt     ``reset_estop``
OUTSIDE_FIELD   the body outline leaves the geofence, or would before it can  halt     ``resume``
                stop (see :func:`geofence`)
OFF_PATH        the cutter is off the plan by more than a cross-track or      halt     ``resume``
                heading limit (wider in turns)
LINK_LOST       no message from the remote link for more than 3 s             halt     ``resume``
DRIVE_FAULT     a motor drive reports a fault, a quick stop, or went silent   halt     ``resume``
LOOP_OVERRUN    the control loop has not ticked for more than 3 periods       halt     automatic, 1 s
NO_RTK_FIX      the last fix is not RTK fixed (GGA quality 4)                 halt     automatic, 1 s
STALE_POSITION  the last fix is older than 0.5 s                              halt     automatic, 1 s
OBSTACLE        radar obstacle closer than 2 m                                halt     automatic, 1 s
RADAR_STALE     no radar scan for more than 0.5 s (blind: obstacles unseen)   halt     automatic, 1 s
OBSTACLE_NEAR   radar obstacle closer than 5 m                                slow     automatic
==============  ============================================================  =======  ===============

The policy behind the last column: a reason clears *automatically* when its condition has stayed clear for
its debounce time (``*_clear_s``), because the condition itself is the whole story (the fix is back and has
held for a second; the person in front of the radar has walked away). Leaving the field and losing the link
mean the mower has been somewhere or done something nobody saw, and a drive fault (or a drive's own
handshake trip) means the machine itself misbehaved, so an operator must look and
:meth:`SafetySupervisor.resume` explicitly; ``resume`` only clears a reason whose condition is gone (for a
drive fault: after ``MotorInterface.reset_faults()`` has brought the drives back). An
emergency stop is latched until :meth:`SafetySupervisor.reset_estop` with the e-stop input released, and a
``resume`` never clears it.

The geofence is the field with each outer boundary grown by ``field_margin_m`` (a headland pass cuts right up
to the edge, so the body may overhang it) and *every exclusion zone kept whole*, whatever its size: growing
the field outward would delete each hole narrower than twice the margin (a 0.3 m tree would stop being an
obstacle), so the holes are cut out of the grown outline at their full size. What is checked is the whole
body outline of the mower (:data:`BodyOutline`, vehicle frame: x forward from the rear axle, y left), at the
pose and along the arc it would drive while braking to a stop at ``stop_decel_mps2``: a mower whose body
would touch a zone stops before it does.

The supervisor only halts: it never drops the mission. The executor keeps its place in the plan and carries
on when ``Decision.autonomy_allowed`` is true again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TypeAlias

import shapely
from shapely import affinity, prepared
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.geometry.base import BaseGeometry

from onboard_agent.watchdog import Watchdog

_Prepared: TypeAlias = "prepared.PreparedGeometry[BaseGeometry]"
"""A prepared shape; generic only in shapely's stubs, so the alias is a string."""

RTK_FIXED = 4
"""NMEA GGA fix quality of an RTK fixed solution (centimetre level)."""


class Reason(StrEnum):
    EMERGENCY_STOP = "emergency_stop"
    OUTSIDE_FIELD = "outside_field"
    LINK_LOST = "link_lost"
    DRIVE_FAULT = "drive_fault"
    LOOP_OVERRUN = "loop_overrun"
    NO_RTK_FIX = "no_rtk_fix"
    STALE_POSITION = "stale_position"
    OBSTACLE = "obstacle"
    RADAR_STALE = "radar_stale"
    OBSTACLE_NEAR = "obstacle_near"
    OFF_PATH = "off_path"


class Action(StrEnum):
    RUN = "run"
    SLOW = "slow"
    HALT = "halt"


class ClearPolicy(StrEnum):
    AUTO = "auto"
    RESUME = "resume"
    RESET = "reset"


POLICY: dict[Reason, ClearPolicy] = {
    Reason.EMERGENCY_STOP: ClearPolicy.RESET,
    Reason.OUTSIDE_FIELD: ClearPolicy.RESUME,
    Reason.LINK_LOST: ClearPolicy.RESUME,
    Reason.DRIVE_FAULT: ClearPolicy.RESUME,
    Reason.LOOP_OVERRUN: ClearPolicy.AUTO,
    Reason.NO_RTK_FIX: ClearPolicy.AUTO,
    Reason.STALE_POSITION: ClearPolicy.AUTO,
    Reason.OBSTACLE: ClearPolicy.AUTO,
    Reason.RADAR_STALE: ClearPolicy.AUTO,
    Reason.OBSTACLE_NEAR: ClearPolicy.AUTO,
    Reason.OFF_PATH: ClearPolicy.RESUME,
}
"""How each reason is cleared (see the module docstring)."""

ACTION: dict[Reason, Action] = {reason: Action.HALT for reason in Reason} | {
    Reason.OBSTACLE_NEAR: Action.SLOW
}


@dataclass(frozen=True)
class SafetyConfig:
    """Thresholds of the supervisor. Times in seconds, distances in metres."""

    required_fix_quality: int = RTK_FIXED
    fix_stale_s: float = 0.5
    fix_clear_s: float = 1.0
    """A regained fix must be RTK fixed and fresh for this long before NO_RTK_FIX / STALE_POSITION clear."""
    obstacle_stop_m: float = 2.0
    obstacle_slow_m: float = 5.0
    obstacle_hysteresis_m: float = 0.5
    """Once halted for an obstacle, it must be this much farther than ``obstacle_stop_m`` to count as gone."""
    obstacle_clear_s: float = 1.0
    radar_timeout_s: float | None = 0.5
    """A radar silent for longer is blind; ``None`` for a mower without radar (then nothing is watched)."""
    slow_speed_mps: float = 0.5
    link_timeout_s: float = 3.0
    loop_period_s: float = 0.02
    loop_overrun_periods: float = 3.0
    loop_clear_s: float = 1.0
    field_margin_m: float = 0.5
    """How far the footprint may reach beyond the field boundary (headland passes cut right up to it)."""
    footprint_front_m: float = 2.2
    footprint_rear_m: float = 0.4
    footprint_half_width_m: float = 1.2
    """The default body outline: the vehicle and its deck as a rectangle around the pose point (the rear
    axle centre), along the heading: ``front`` ahead of it, ``rear`` behind it, ``half_width`` to each side.
    A supervisor given its own ``body_outline`` ignores these."""
    zone_tolerance_m: float = 0.1
    """How deep the body may reach into an exclusion zone before it counts as touching it. The planner runs
    the deck tangent to a zone, and the follower stops up to 7 cm past a planned cusp (measured beside a
    0.3 m tree), so a zero tolerance halts every swath that ends at a tree. The zone itself is kept whole;
    a planner that leaves a clearance lets this come down to 0."""
    stop_decel_mps2: float | None = 0.8
    """The braking the geofence counts on: the body is checked along the arc it drives while stopping from
    its present speed (``None``: at the present pose only)."""
    off_path_m: float = 0.3
    """Cutter cross-track limit on swaths, headland passes and transits (the planned cutting width's
    overlap is about a tenth of it, so a larger error leaves a strip unmowed or strays towards a zone)."""
    off_path_turn_m: float = 1.0
    """Cutter cross-track limit in turns and S-shifts, and while settling onto a leg after a cusp: there the
    tracker follows curvature steps that the steering rate cannot (measured with matched models: 0.43 m in
    the paper field's turns, 0.71 m in a reverse transit around a tree that starts at a cusp). Smooth
    manoeuvres would let it come down to about 0.5 m."""
    off_path_heading_deg: float = 25.0
    """Heading limit on swaths, headland passes and transits."""
    off_path_turn_heading_deg: float = 50.0
    """Heading limit in turns (and while settling onto a leg after a start or a cusp)."""

    def __post_init__(self) -> None:
        positive = (
            "fix_stale_s",
            "link_timeout_s",
            "loop_period_s",
            "loop_overrun_periods",
            "obstacle_stop_m",
            "off_path_m",
            "off_path_turn_m",
            "off_path_heading_deg",
            "off_path_turn_heading_deg",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"SafetyConfig.{name} must be positive, got {getattr(self, name)!r}")
        if self.obstacle_slow_m < self.obstacle_stop_m:
            raise ValueError("SafetyConfig.obstacle_slow_m must not be less than obstacle_stop_m")


@dataclass(frozen=True)
class PathError:
    """The cutter against the plan: signed cross-track (left of travel positive) and heading error."""

    cross_track_m: float
    heading_rad: float
    in_turn: bool = False
    """A turn or S-shift, or settling onto a leg after a start or a cusp: the wider limits apply."""


@dataclass(frozen=True)
class SafetyInputs:
    """What the supervisor sees in one cycle. Times are on the same clock as ``now``; ``None`` means never.

    ``position`` is the pose point (rear axle centre) in the field's local metres; with ``heading_rad``
    (east = 0, counter-clockwise) the whole footprint is checked, without it only the point.
    """

    fix_quality: int = 0
    last_fix_time: float | None = None
    obstacle_distance_m: float | None = None
    """Nearest obstacle in the last radar scan; ``None`` when the scan saw nothing."""
    last_radar_time: float | None = None
    last_link_time: float | None = None
    last_loop_tick: float | None = None
    position: tuple[float, float] | None = None
    heading_rad: float | None = None
    speed_mps: float = 0.0
    """Signed speed of the rear axle (negative in reverse), for the braking look-ahead of the geofence."""
    curvature: float = 0.0
    """Signed curvature the rear axle drives on (1/m, left positive): ``tan(steering) / wheelbase``."""
    path_error: PathError | None = None
    """How far the cutter is off the plan, while a mission is driven (``None``: nothing to follow)."""
    braking_path: tuple[tuple[float, float, float], ...] | None = None
    """Rear-axle poses ``(x, y, yaw)`` the mower passes through while braking, when the caller knows them
    better than the present arc (along the plan ahead: :func:`~onboard_agent.control.offpath.braking_path`
    over :func:`braking_distance`)."""
    estop: bool = False
    drive_faults: tuple[str, ...] = ()
    """``MotorStatus.faults``: what is wrong with the motor drives, if anything."""


@dataclass(frozen=True)
class Finding:
    """One active reason: why, since when, and whether its condition is still there."""

    reason: Reason
    message: str
    since: float
    condition_present: bool

    @property
    def action(self) -> Action:
        return ACTION[self.reason]

    @property
    def clears_by(self) -> ClearPolicy:
        return POLICY[self.reason]


@dataclass(frozen=True)
class Decision:
    """The verdict of one cycle. ``findings`` holds every active reason, halting ones first."""

    now: float
    action: Action
    speed_limit_mps: float | None
    """0.0 when halted, the slow speed when slowing down, ``None`` when unrestricted."""
    findings: tuple[Finding, ...] = ()
    raised: tuple[Reason, ...] = ()
    """Reasons that became active in this cycle (for the event stream)."""
    cleared: tuple[Reason, ...] = ()
    """Reasons that stopped being active in this cycle."""

    @property
    def halted(self) -> bool:
        """Traction must be 0 and the blade off."""
        return self.action is Action.HALT

    @property
    def blade_allowed(self) -> bool:
        return not self.halted

    @property
    def autonomy_allowed(self) -> bool:
        """The mission may drive on (possibly slowly)."""
        return not self.halted

    @property
    def emergency(self) -> bool:
        """An emergency stop is active: use ``MotorInterface.quick_stop()`` rather than ``stop()``."""
        return any(f.reason is Reason.EMERGENCY_STOP for f in self.findings)

    def limit_wheel_speeds(self, speeds_mps: Sequence[float]) -> tuple[float, ...]:
        """Scale the wheel speeds so the fastest is within ``speed_limit_mps``, keeping their ratios (the
        Ackermann differential of the paper's eq. 3 stays right when slowed down)."""
        speeds = tuple(float(v) for v in speeds_mps)
        if self.speed_limit_mps is None:
            return speeds
        fastest = max((abs(v) for v in speeds), default=0.0)
        if fastest <= self.speed_limit_mps:
            return speeds
        scale = self.speed_limit_mps / fastest
        return tuple(v * scale for v in speeds)

    @property
    def reasons(self) -> tuple[Reason, ...]:
        return tuple(f.reason for f in self.findings)

    @property
    def awaiting_operator(self) -> tuple[Reason, ...]:
        """Latched reasons whose condition is gone: a ``resume()`` (or ``reset_estop()``) would clear them."""
        return tuple(
            f.reason for f in self.findings if f.clears_by is not ClearPolicy.AUTO and not f.condition_present
        )

    @property
    def message(self) -> str:
        return "; ".join(f.message for f in self.findings) if self.findings else "all clear"


@dataclass
class _Active:
    message: str
    since: float
    present: bool = True
    clear_since: float | None = None


@dataclass
class SafetySupervisor:
    """Evaluate :class:`SafetyInputs` against :class:`SafetyConfig` once per control cycle."""

    config: SafetyConfig = field(default_factory=SafetyConfig)
    field_polygon: BaseGeometry | None = None
    body_outline: BodyOutline | None = None
    """The mower's body in the vehicle frame (x forward from the rear axle, y left, metres): a shapely
    Polygon or its corners; default the rectangle of ``config.footprint_*``."""
    _body: Polygon = field(init=False, repr=False)  # the outline the geofence checks now
    _default_body: Polygon = field(init=False, repr=False)
    _active: dict[Reason, _Active] = field(default_factory=dict, init=False, repr=False)
    _fix_watch: Watchdog | None = field(default=None, init=False, repr=False)
    _link_watch: Watchdog | None = field(default=None, init=False, repr=False)
    _loop_watch: Watchdog | None = field(default=None, init=False, repr=False)
    _radar_watch: Watchdog | None = field(default=None, init=False, repr=False)
    _estop_requested: str | None = field(default=None, init=False, repr=False)
    _reported: frozenset[Reason] = field(default=frozenset(), init=False, repr=False)
    _allowed_area: _Prepared | None = field(default=None, init=False, repr=False)
    _outer: _Prepared | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self._default_body = body_polygon(self.body_outline, self.config)
        self._body = self._default_body
        self.set_field(self.field_polygon)

    # -- commands -----------------------------------------------------------------------------------------

    def set_field(
        self,
        polygon: BaseGeometry | None,
        corridors: Sequence[BaseGeometry] = (),
        body: BodyOutline | None = None,
    ) -> None:
        """The field the mower must stay in (local metres), or ``None`` to not check (transit, manual).

        ``corridors``: where else the mower may be, exactly (the planned hops between the parts of a
        multi-part field); exclusion zones stay out of bounds in them too. ``body``: the outline kept in
        this field (the mission's plan was checked for it); ``None``: the supervisor's own."""
        if polygon is not None and (polygon.is_empty or not polygon.is_valid):
            raise ValueError("the field polygon must be a valid, non-empty polygon in local metres")
        self._body = self._default_body if body is None else body_polygon(body, self.config)
        self.field_polygon = polygon
        margin = self.config.field_margin_m
        outer = None if polygon is None else shapely.union_all([_grown_outline(polygon, margin), *corridors])
        self._allowed_area = None if polygon is None else prepared.prep(geofence(polygon, margin, corridors))
        self._outer = None if outer is None else prepared.prep(outer)

    def emergency_stop(self, source: str = "remote command") -> None:
        """Latch an emergency stop from software (a remote e-stop command); it acts on the next update."""
        self._estop_requested = source

    @property
    def estop_latched(self) -> bool:
        """Whether an emergency stop holds the mower (asked for, or latched until :meth:`reset_estop`)."""
        return self._estop_requested is not None or Reason.EMERGENCY_STOP in self._active

    def reset_estop(self, *, estop_pressed: bool) -> bool:
        """Clear a latched emergency stop, if the e-stop button is released. True if none remains."""
        if estop_pressed:
            return False
        self._estop_requested = None
        self._active.pop(Reason.EMERGENCY_STOP, None)
        return True

    def resume(self) -> tuple[Reason, ...]:
        """Operator's resume: clear latched reasons (field, link) whose condition is gone.

        Returns the halting reasons that remain active (empty: autonomy may go on at the next update).
        An emergency stop is not cleared here; see :meth:`reset_estop`.
        """
        for reason, state in list(self._active.items()):
            if POLICY[reason] is ClearPolicy.RESUME and not state.present:
                del self._active[reason]
        return tuple(r for r in self._active if ACTION[r] is Action.HALT)

    # -- the cycle ----------------------------------------------------------------------------------------

    def update(self, now: float, inputs: SafetyInputs) -> Decision:
        conditions = self._conditions(now, inputs)
        for reason in Reason:
            self._track(reason, conditions.get(reason), now)
        before, after = self._reported, frozenset(self._active)
        self._reported = after

        findings = tuple(
            sorted(
                (Finding(r, s.message, s.since, s.present) for r, s in self._active.items()),
                key=lambda f: (f.action is not Action.HALT, list(Reason).index(f.reason)),
            )
        )
        if any(f.action is Action.HALT for f in findings):
            action, limit = Action.HALT, 0.0
        elif findings:
            action, limit = Action.SLOW, self.config.slow_speed_mps
        else:
            action, limit = Action.RUN, None
        order = list(Reason)
        return Decision(
            now=now,
            action=action,
            speed_limit_mps=limit,
            findings=findings,
            raised=tuple(sorted(after - before, key=order.index)),
            cleared=tuple(sorted(before - after, key=order.index)),
        )

    def _track(self, reason: Reason, message: str | None, now: float) -> None:
        state = self._active.get(reason)
        if message is not None:
            if state is None:
                self._active[reason] = _Active(message, now)
            else:
                state.message, state.present, state.clear_since = message, True, None
            return
        if state is None:
            return
        state.present = False
        if POLICY[reason] is not ClearPolicy.AUTO:
            return
        if state.clear_since is None:
            state.clear_since = now
        if now - state.clear_since >= self._clear_time(reason):
            del self._active[reason]

    def _clear_time(self, reason: Reason) -> float:
        c = self.config
        return {
            Reason.LOOP_OVERRUN: c.loop_clear_s,
            Reason.NO_RTK_FIX: c.fix_clear_s,
            Reason.STALE_POSITION: c.fix_clear_s,
            Reason.OBSTACLE: c.obstacle_clear_s,
            Reason.RADAR_STALE: c.obstacle_clear_s,
        }.get(reason, 0.0)

    def _conditions(self, now: float, inputs: SafetyInputs) -> dict[Reason, str]:
        """Every condition that holds this period, with its message, in the order they are reported."""
        return {
            **self._stop_conditions(inputs),
            **self._watchdog_conditions(now, inputs),
            **self._position_fix_conditions(now, inputs),
            **self._obstacle_conditions(now, inputs),
            **self._path_conditions(inputs),
        }

    def _stop_conditions(self, inputs: SafetyInputs) -> dict[Reason, str]:
        """The e-stop (pressed or requested) and faulted motor drives."""
        found: dict[Reason, str] = {}
        if inputs.estop or self._estop_requested is not None:
            found[Reason.EMERGENCY_STOP] = (
                "emergency stop pressed" if inputs.estop else f"emergency stop ({self._estop_requested})"
            )
        if inputs.drive_faults:
            found[Reason.DRIVE_FAULT] = "motor drives: " + "; ".join(inputs.drive_faults)
        return found

    def _watchdog_conditions(self, now: float, inputs: SafetyInputs) -> dict[Reason, str]:
        """The remote link and the control loop, each silent for longer than it may be."""
        c = self.config
        found: dict[Reason, str] = {}
        self._link_watch = _fed(self._link_watch, c.link_timeout_s, now, inputs.last_link_time)
        if self._link_watch.expired(now):
            found[Reason.LINK_LOST] = f"no message from the remote link for {self._link_watch.age(now):.1f} s"

        loop_budget = c.loop_period_s * c.loop_overrun_periods
        self._loop_watch = _fed(self._loop_watch, loop_budget, now, inputs.last_loop_tick)
        if self._loop_watch.expired(now):
            age = self._loop_watch.age(now)
            found[Reason.LOOP_OVERRUN] = (
                f"control loop overrun: no tick for {age * 1000:.0f} ms ({age / c.loop_period_s:.1f} periods)"
            )
        return found

    def _position_fix_conditions(self, now: float, inputs: SafetyInputs) -> dict[Reason, str]:
        """The GNSS fix: not RTK fixed, or too old."""
        c = self.config
        found: dict[Reason, str] = {}
        if inputs.fix_quality != c.required_fix_quality:
            found[Reason.NO_RTK_FIX] = (
                f"GNSS fix quality {inputs.fix_quality}, need {c.required_fix_quality} (RTK fixed)"
            )
        self._fix_watch = _fed(self._fix_watch, c.fix_stale_s, now, inputs.last_fix_time)
        if self._fix_watch.expired(now):
            found[Reason.STALE_POSITION] = f"position is stale: last fix {self._fix_watch.age(now):.2f} s ago"
        return found

    def _obstacle_conditions(self, now: float, inputs: SafetyInputs) -> dict[Reason, str]:
        """The radar: silent for too long, or an obstacle close enough to slow down or stop for."""
        c = self.config
        found: dict[Reason, str] = {}
        if c.radar_timeout_s is not None:
            self._radar_watch = _fed(self._radar_watch, c.radar_timeout_s, now, inputs.last_radar_time)
            if self._radar_watch.expired(now):
                found[Reason.RADAR_STALE] = (
                    f"radar silent for {self._radar_watch.age(now):.2f} s: obstacles unseen"
                )

        d = inputs.obstacle_distance_m
        if d is not None and math.isfinite(d):
            stop_at = c.obstacle_stop_m + (
                c.obstacle_hysteresis_m if Reason.OBSTACLE in self._active else 0.0
            )
            if d < stop_at:
                found[Reason.OBSTACLE] = f"obstacle at {d:.1f} m (stop below {c.obstacle_stop_m:.1f} m)"
            elif d < c.obstacle_slow_m:
                found[Reason.OBSTACLE_NEAR] = (
                    f"obstacle at {d:.1f} m, slowing down (below {c.obstacle_slow_m:.1f} m)"
                )
        return found

    def _path_conditions(self, inputs: SafetyInputs) -> dict[Reason, str]:
        """The vehicle (or its braking path) outside the field or in an exclusion zone, and the cutter
        off the plan."""
        found: dict[Reason, str] = {}
        if self._allowed_area is not None and inputs.position is not None:
            outside = self._outside_field(inputs)
            if outside is not None:
                found[Reason.OUTSIDE_FIELD] = outside

        if inputs.path_error is not None:
            off = self._off_path(inputs.path_error)
            if off is not None:
                found[Reason.OFF_PATH] = off
        return found

    def _off_path(self, err: PathError) -> str | None:
        c = self.config
        limit_m = c.off_path_turn_m if err.in_turn else c.off_path_m
        limit_deg = c.off_path_turn_heading_deg if err.in_turn else c.off_path_heading_deg
        where = "in a turn" if err.in_turn else "on a work pass"
        if not abs(err.cross_track_m) <= limit_m:
            return f"cutter {abs(err.cross_track_m):.2f} m off the plan {where} (limit {limit_m:.2f} m)"
        heading_deg = math.degrees(abs(err.heading_rad))
        if not heading_deg <= limit_deg:
            return f"heading {heading_deg:.0f} deg off the plan {where} (limit {limit_deg:.0f} deg)"
        return None

    def _outside_field(self, inputs: SafetyInputs) -> str | None:
        assert self._allowed_area is not None and self.field_polygon is not None
        assert inputs.position is not None
        point = Point(inputs.position)
        shapes: list[BaseGeometry]
        if inputs.heading_rad is None:
            shapes = [point]
        else:
            poses = inputs.braking_path or braking_poses(
                inputs.position, inputs.heading_rad, inputs.speed_mps, inputs.curvature, self.config
            )
            shapes = [place_body(self._body, pose) for pose in poses]
        for k, shape in enumerate(shapes):
            if self._allowed_area.contains(shape):
                continue
            assert self._outer is not None
            if not self._outer.contains(shape):
                where = "outside" if not self.field_polygon.contains(point) else "reaching out of"
                return (
                    f"vehicle {where} the field{' while braking' if k else ''} "
                    f"(margin {self.config.field_margin_m:.2f} m); "
                    f"pose {self.field_polygon.boundary.distance(point):.2f} m from the boundary"
                )
            zone = self._zone_touched(shape)
            if zone is not None:
                return f"body {'would touch' if k else 'touches'} an exclusion zone ({zone})"
        return None

    def _zone_touched(self, shape: BaseGeometry) -> str | None:
        """The zone the body reaches into deeper than ``zone_tolerance_m``, if any."""
        assert self.field_polygon is not None
        tol = self.config.zone_tolerance_m
        core = shape.buffer(-tol) if tol > 0 else shape
        if core.is_empty:
            core = shape.centroid
        for zone in exclusion_zones(self.field_polygon):
            if zone.intersects(core):
                c = zone.centroid
                return f"{zone.area:.2f} m2 at {c.x:.1f}, {c.y:.1f}"
        return None


BodyOutline = Polygon | Sequence[tuple[float, float]]
"""A body outline in the vehicle frame: x forward from the rear axle, y left, metres."""


def deck_outline(cutter_offset_m: float, cut_width_m: float) -> Polygon:
    """The cutting deck as the planner keeps it in the field and out of every zone: a disc of half the
    cutting width around the cutter centre, ``cutter_offset_m`` ahead of the rear axle."""
    return Point(cutter_offset_m, 0.0).buffer(cut_width_m / 2.0, quad_segs=16)


def body_polygon(outline: BodyOutline | None, config: SafetyConfig) -> Polygon:
    """The outline as a valid polygon; ``None``: the rectangle of the config's ``footprint_*``."""
    if outline is None:
        return footprint((0.0, 0.0), 0.0, config)
    try:
        body = (
            outline if isinstance(outline, Polygon) else Polygon([(float(x), float(y)) for x, y in outline])
        )
    except (TypeError, ValueError) as exc:
        raise ValueError(f"the body outline must be a polygon's corners (x, y) in metres: {exc}") from exc
    if body.is_empty or not body.is_valid or body.area <= 0:
        raise ValueError("the body outline must be a valid polygon of positive area (vehicle frame, metres)")
    return body


def place_body(body: Polygon, pose: tuple[float, float, float]) -> Polygon:
    """The body outline at a pose ``(x, y, yaw)`` of the rear axle, in the field's local metres."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    # rotated about the rear axle, then moved to the pose: one affine transform (it runs several times in
    # every control period, for each pose of the braking path)
    return affinity.affine_transform(body, (c, -s, s, c, x, y))


def braking_distance(speed_mps: float, config: SafetyConfig) -> float:
    """How far the mower runs on while braking from ``speed_mps`` at ``config.stop_decel_mps2``."""
    decel = config.stop_decel_mps2
    return 0.0 if decel is None or decel <= 0 else speed_mps * speed_mps / (2.0 * decel)


def braking_poses(
    position: tuple[float, float],
    heading_rad: float,
    speed_mps: float,
    curvature: float,
    config: SafetyConfig,
) -> list[tuple[float, float, float]]:
    """The present pose, then poses every 0.25 m along the arc driven while braking to a stop."""
    x, y = position
    poses = [(x, y, heading_rad)]
    distance = braking_distance(speed_mps, config)
    if distance <= 0.0:
        return poses
    sign = 1.0 if speed_mps > 0 else -1.0
    steps = max(1, math.ceil(distance / 0.25))
    for i in range(1, steps + 1):
        s = sign * distance * i / steps
        yaw = heading_rad + curvature * s
        if abs(curvature * s) < 1e-9:
            px, py = x + s * math.cos(heading_rad), y + s * math.sin(heading_rad)
        else:
            r = 1.0 / curvature
            px = x + r * (math.sin(yaw) - math.sin(heading_rad))
            py = y - r * (math.cos(yaw) - math.cos(heading_rad))
        poses.append((px, py, yaw))
    return poses


def exclusion_zones(field_polygon: BaseGeometry) -> list[Polygon]:
    """Every hole of the field (each part's inner rings), as polygons at their full size."""
    return [Polygon(ring) for part in _parts(field_polygon) for ring in part.interiors]


def geofence(
    field_polygon: BaseGeometry, margin_m: float, corridors: Sequence[BaseGeometry] = ()
) -> BaseGeometry:
    """Where the body may be: each part's outer boundary grown by ``margin_m`` (and the ``corridors``),
    every exclusion zone cut out whole (a buffer of the whole field would close each hole narrower than
    ``2 * margin_m``)."""
    outer = shapely.union_all([_grown_outline(field_polygon, margin_m), *corridors])
    zones = exclusion_zones(field_polygon)
    return outer.difference(shapely.union_all(zones)) if zones else outer


def _grown_outline(field_polygon: BaseGeometry, margin_m: float) -> BaseGeometry:
    parts = _parts(field_polygon)
    return shapely.union_all([Polygon(p.exterior).buffer(margin_m, join_style="mitre") for p in parts])


def _parts(geom: BaseGeometry) -> list[Polygon]:
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon)]


def footprint(position: tuple[float, float], heading_rad: float, config: SafetyConfig) -> Polygon:
    """The vehicle-and-deck rectangle at a pose, in the field's local metres."""
    x, y = position
    cos_h, sin_h = math.cos(heading_rad), math.sin(heading_rad)
    corners: Sequence[tuple[float, float]] = (
        (config.footprint_front_m, config.footprint_half_width_m),
        (-config.footprint_rear_m, config.footprint_half_width_m),
        (-config.footprint_rear_m, -config.footprint_half_width_m),
        (config.footprint_front_m, -config.footprint_half_width_m),
    )
    return Polygon([(x + a * cos_h - b * sin_h, y + a * sin_h + b * cos_h) for a, b in corners])


def _fed(watch: Watchdog | None, timeout_s: float, now: float, last: float | None) -> Watchdog:
    """A watchdog armed at the supervisor's first update and kicked with the input's latest time."""
    if watch is None:
        watch = Watchdog(timeout_s, started_at=now if last is None else min(last, now))
    if last is not None:
        watch.kick(last)
    return watch
