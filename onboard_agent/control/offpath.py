"""How far the cutter is off the plan it drives: the input of the safety supervisor's ``off_path`` reason.

The tracker follows the rear axle's path (``rear_axle_plan``), but what must stay on the plan is the cutter:
:class:`PathWatch` projects the estimated cutter centre (``cutter_offset`` ahead of the rear axle) onto the
plan's own legs, the leg the follower is on, and reports its signed cross-track and heading error. Turns and
S-shifts get the supervisor's wider limits (``in_turn``), and so does the time right after a cusp, while the
mower closes the gap to the new leg at low speed (``settle_s``, or until the follower is settled).

The heading error is that of the cutter's own direction of travel: on a curve of the rear axle (curvature
``k = tan(steer) / L``) the cutter, ``d`` ahead, moves at ``atan(k d)`` from the body axis (16 degrees on the
2.77 m minimum radius).

Before the mower has first settled onto the plan (it may start a metre beside it and drive onto it) there
is nothing to be off: the watch reports nothing, and the geofence keeps the approach in the field.

:func:`braking_path` gives the geofence the poses the mower passes through while it brakes: along the plan
ahead (the tracker keeps to it; ``off_path`` bounds how far it may be from it), not along the present arc,
which would cut every planned turn short.
"""

from __future__ import annotations

import math

from onboard_agent.control.base import VehicleState, travel_yaw
from onboard_agent.control.follower import PathFollower
from onboard_agent.control.path import LegPath, wrap_angle
from onboard_agent.plan import Plan
from onboard_agent.safety import PathError


class PathWatch:
    """The cutter against ``plan`` (cutter coordinates, the same segments the follower drives)."""

    def __init__(
        self, plan: Plan, cutter_offset: float, *, wheelbase: float = 1.6, settle_s: float = 3.0
    ) -> None:
        self.paths = [LegPath(leg) for leg in plan.legs()]
        # turns, the hops between the parts of a field (kinked at both ends) and the cleanup stage's short
        # passes (driven in from a turn and backed out, never long enough to settle): the wider limits
        self.wide = [s.kind == "turn" or s.leaves_field or s.cleanup for s in plan.segments]
        n = len(plan.segments)
        self.after_hop = [i > 0 and plan.segments[i - 1].leaves_field for i in range(n)]
        self.before_hop = [i + 1 < n and plan.segments[i + 1].leaves_field for i in range(n)]
        self._segment = -1
        self._segment_since = 0.0
        self.cutter_offset = cutter_offset
        self.settle_s = settle_s
        self.wheelbase = wheelbase
        self.hop_turn_m = 3.0  # before a hop's kink the mower starts turning onto it
        self._leg = -1
        self._leg_since = 0.0
        self._acquired = False

    def error(self, follower: PathFollower, state: VehicleState, t: float) -> PathError | None:
        """The cutter's error at the estimated rear-axle ``state``, on the follower's present leg."""
        status = follower.status
        if follower.done or status is None or not 0 <= status.leg < len(self.paths):
            return None
        self._acquired = self._acquired or follower.settled
        if not self._acquired:
            return None
        if status.leg != self._leg:
            self._leg, self._leg_since = status.leg, t
        path = self.paths[self._leg]
        # the search starts where the follower is on the plan: a leg of headland loops passes close to itself
        station = path.segment_start.get(status.segment, 0.0) + status.segment_progress_m
        hint = path.edge_at(station)
        cx = state.x + self.cutter_offset * math.cos(state.yaw)
        cy = state.y + self.cutter_offset * math.sin(state.yaw)
        p = path.project(cx, cy, hint)
        slip = math.atan(math.tan(state.steer) / self.wheelbase * self.cutter_offset)
        heading = wrap_angle(travel_yaw(state.yaw + slip, path.direction) - p.heading)
        settling = t - self._leg_since < self.settle_s or not follower.settled
        seg = path.segment_of_edge(p.edge)
        if seg != self._segment:
            self._segment, self._segment_since = seg, t
        joining = self.after_hop[seg] and t - self._segment_since < self.settle_s
        if self.before_hop[seg]:
            end = path.segment_start.get(seg + 1, path.total)
            joining = joining or end - p.s < self.hop_turn_m
        in_turn = settling or self.wide[seg] or joining
        return PathError(cross_track_m=p.e, heading_rad=heading, in_turn=in_turn)


def braking_path(
    follower: PathFollower, state: VehicleState, distance_m: float, step_m: float = 0.25
) -> tuple[tuple[float, float, float], ...]:
    """Rear-axle poses ``(x, y, body yaw)`` from ``state`` along the follower's leg for ``distance_m``
    (to the leg's end at most: the mower stops at a cusp), keeping the present offset from the plan."""
    pose = (state.x, state.y, state.yaw)
    if follower.done or distance_m <= 0:
        return (pose,)
    path = follower.path
    p = path.project(state.x, state.y, follower.hint)
    ox, oy = state.x - p.x, state.y - p.y
    turn = 0.0 if path.direction > 0 else math.pi
    poses = [pose]
    for k in range(1, math.ceil(distance_m / step_m) + 1):
        s = min(p.s + k * step_m, path.total)
        x, y, heading = path.point_at(s)
        poses.append((x + ox, y + oy, heading + turn))
        if s >= path.total:
            break
    return tuple(poses)
