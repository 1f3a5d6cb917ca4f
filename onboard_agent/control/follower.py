"""Following a whole plan: legs, cusps (stop, switch direction, continue), speed profile and progress.

The follower owns the speed: it accelerates and decelerates at bounded rates, keeps to each leg's speed
profile (slower where the path's curvature changes faster than the steering can follow, see ``speed``),
slows down to a creep speed when the end of a leg (a cusp, or the end of the plan) approaches, stops there,
switches to the next leg in the opposite direction and drives on. Before moving off (at the start and after
every cusp) it pre-steers: standing still, it turns the wheels to the tracker's command for the new leg,
typically the curvature of an S-shift that starts right at the cusp, and waits until the steering is there;
then it keeps to ``settle_speed`` until the vehicle is on the new leg (within ``settled_e`` and
``settled_heading``), so that a transient after a cusp runs at low speed, where the steering lag and rate
limit cost least.

The steering comes from a tracker (``Controller``); a tracker that does not support reverse (Stanley) has
reverse legs driven by ``reverse_controller``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard_agent.control.base import Controller, PathRef, VehicleState, travel_yaw
from onboard_agent.control.path import LegPath, wrap_angle
from onboard_agent.control.pure_pursuit import PurePursuitController
from onboard_agent.control.speed import SpeedProfile
from onboard_agent.plan import Plan, PlanSegment


@dataclass(frozen=True)
class Command:
    steer: float  # rad, left positive
    speed: float  # m/s, negative in reverse


@dataclass(frozen=True)
class FollowerStatus:
    state: str  # tracking | stopping | done
    leg: int
    segment: int  # index into Plan.segments
    seq: int
    kind: str
    cutting: bool
    direction: int
    cross_track_m: float  # estimated, rear axle, left of travel positive
    heading_error_rad: float
    segment_progress_m: float  # along the current segment
    progress_m: float  # along the whole plan
    plan_length_m: float
    cusps: int

    @property
    def fraction(self) -> float:
        return min(1.0, self.progress_m / self.plan_length_m) if self.plan_length_m > 0 else 1.0


class PathFollower:
    def __init__(
        self,
        plan: Plan,
        controller: Controller,
        speed: float = 1.5,
        *,
        reverse_controller: Controller | None = None,
        accel: float = 0.8,
        decel: float = 0.8,
        creep_speed: float = 0.15,
        end_tolerance: float = 0.03,
        stopped_speed: float = 0.02,
        wheelbase: float = 1.6,
        steer_rate: float = math.radians(40.0),
        presteer_tolerance: float = math.radians(1.0),
        presteer_timeout_s: float = 2.5,
        settle_speed: float = 0.5,
        settled_e: float = 0.03,
        settled_heading: float = math.radians(2.0),
    ) -> None:
        if speed <= 0:
            raise ValueError("speed must be positive")
        self.plan = plan
        self.controller = controller
        self.reverse_controller = reverse_controller
        if not controller.supports_reverse and reverse_controller is None:
            self.reverse_controller = PurePursuitController()
        self.speed = speed
        self.accel, self.decel = accel, decel
        self.creep_speed = creep_speed
        self.end_tolerance = end_tolerance
        self.stopped_speed = stopped_speed
        self.paths = [LegPath(leg) for leg in plan.legs()]
        self.profiles = [
            SpeedProfile(p, speed, wheelbase=wheelbase, steer_rate=steer_rate, decel=decel, creep=creep_speed)
            for p in self.paths
        ]
        self.presteer_tolerance = presteer_tolerance
        self.presteer_timeout_s = presteer_timeout_s
        self._presteer_s: float | None = 0.0  # time spent pre-steering; None once moving
        self.settle_speed = settle_speed
        self.settled_e, self.settled_heading = settled_e, settled_heading
        self._settled = False  # on the path (within settled_e, settled_heading) since the last cusp
        # progress is counted in the plan's own lengths (a rear-axle plan keeps those of the cutter's path)
        self._leg_length = [sum(plan.segments[k].length for k in p.leg.segment_indices) for p in self.paths]
        self._leg_start = [0.0]
        for length in self._leg_length[:-1]:
            self._leg_start.append(self._leg_start[-1] + length)
        self.plan_length = self._leg_start[-1] + self._leg_length[-1]
        self.leg = 0
        self.hint: int | None = None  # first projection searches the whole first leg
        self.state = "tracking"
        self.cusps = 0
        self._v_cmd = 0.0
        self.paused = False  # e.g. no RTK fix: brake to a stop and hold the position on the plan
        self._status: FollowerStatus | None = None

    @property
    def path(self) -> LegPath:
        return self.paths[self.leg]

    @property
    def done(self) -> bool:
        return self.state == "done"

    @property
    def settled(self) -> bool:
        """On the leg (within ``settled_e`` and ``settled_heading``) since the last start or cusp."""
        return self._settled

    @property
    def status(self) -> FollowerStatus | None:
        return self._status

    def active_controller(self) -> Controller:
        if self.path.direction < 0 and not self.controller.supports_reverse:
            assert self.reverse_controller is not None
            return self.reverse_controller
        return self.controller

    def _target_speed(self, s: float, remaining: float) -> float:
        if self.state != "tracking" or self.paused or self._presteer_s is not None:
            return 0.0
        brake = math.sqrt(2.0 * self.decel * max(remaining, 0.0)) + self.creep_speed
        limit = self.speed if self._settled else min(self.speed, self.settle_speed)
        return min(limit, brake, max(self.profiles[self.leg].at(s), self.creep_speed))

    def _leg_fraction(self, s: float) -> float:
        if self.state != "tracking" or self.path.total <= 0:
            return 1.0
        return min(max(s / self.path.total, 0.0), 1.0)

    def _presteer_done(self, state: VehicleState, steer: float, dt: float) -> None:
        """Leaves the pre-steer pause once the steering has reached the command (or after a timeout)."""
        if self._presteer_s is None:
            return
        self._presteer_s += dt
        arrived = abs(state.steer - steer) <= self.presteer_tolerance
        if arrived or self._presteer_s >= self.presteer_timeout_s:
            self._presteer_s = None

    def _ramp(self, target: float, dt: float) -> float:
        step = (self.accel if abs(target) > abs(self._v_cmd) else self.decel) * dt
        self._v_cmd += max(-step, min(step, target - self._v_cmd))
        return self._v_cmd

    def update(self, state: VehicleState, dt: float) -> Command:
        """One control step from the estimated rear-axle state; returns the steering and speed command."""
        if self.state == "done":
            return Command(state.steer, self._ramp(0.0, dt))
        path = self.path
        p = path.project(state.x, state.y, self.hint)
        self.hint = p.edge
        remaining = path.total - p.s
        if self.state == "tracking" and remaining <= self.end_tolerance:
            self.state = "stopping"
        if self.state == "stopping" and abs(state.v) < self.stopped_speed and abs(self._v_cmd) < 1e-3:
            if self.leg + 1 < len(self.paths):
                self.leg += 1
                self.cusps += 1
                self.state = "tracking"
                self._presteer_s = 0.0
                self._settled = False
                path = self.path
                p = path.project(state.x, state.y, 0)
                self.hint = p.edge
                remaining = path.total - p.s
            else:
                self.state = "done"
        heading_error = wrap_angle(travel_yaw(state.yaw, path.direction) - p.heading)
        if abs(p.e) <= self.settled_e and abs(heading_error) <= self.settled_heading:
            self._settled = True
        speed = self._ramp(path.direction * self._target_speed(p.s, remaining), dt)
        ref = PathRef(path, path.direction, speed, self.hint)
        steer, speed_out = self.active_controller().steer(state, ref, dt)
        if self.state == "tracking" and not self.paused:
            self._presteer_done(state, steer, dt)
        seg_index = path.segment_of_edge(p.edge)
        seg: PlanSegment = self.plan.segments[seg_index]
        self._status = FollowerStatus(
            state=self.state,
            leg=self.leg,
            segment=seg_index,
            seq=seg.seq,
            kind=seg.kind,
            cutting=seg.cutting and self.state != "done",  # the blade stops with the plan
            direction=path.direction,
            cross_track_m=p.e,
            heading_error_rad=heading_error,
            segment_progress_m=max(p.s - path.segment_start[seg_index], 0.0),
            progress_m=self._leg_start[self.leg] + self._leg_length[self.leg] * self._leg_fraction(p.s),
            plan_length_m=self.plan_length,
            cusps=self.cusps,
        )
        return Command(steer, speed_out)
