"""The way back: a transit that takes a standing mower to the start of its mission or to a home point.

Why here, in the backend's planner, and not on the mower: the backend holds the field with every exclusion
zone and the mower's announced body, and it already plans every transit of a coverage plan with the same
pieces. The way back is planned like one of those transits and sent to the mower as a plan of one kind,
``transit`` with the cutter off, over the mission path (``MissionOrder``), so the mower drives it with its
tracking controller under its whole safety envelope (obstacle stop, geofence with the body outline, link
loss), exactly as it drives a mission; nothing on the mower has to learn a second way of moving.

The way (cutter-centre coordinates, as every plan) is made of forward Dubins paths on the cutter's turning
radius ``sqrt(R^2 + d^2)`` (:func:`~backend.planning.turns.dubins_candidates`; the rear axle then never turns
tighter than R, the same rule as :class:`~backend.planning.types.PlanParams`), sampled every 0.2 m:

1. straight from the mower's pose to the target, if the body swept along it stays inside;
2. else through one waypoint (:meth:`~backend.planning.route.Router.connect`);
3. else either of these after backing up straight 1, 2, 4 or 8 m (a mower that stopped facing the
   boundary or a zone has no room to turn ahead of it), the reverse checked as driven in reverse;
4. else through two waypoints, cheapest straight-line detour first, from the pose or after backing up.

Waypoints lie on rings inside the field and around every exclusion zone, far enough from both that the
body fits there whatever its heading, with both headings along the ring. Every candidate is checked by the
planner's exact body sweep (:func:`~backend.planning.footprint.sweep`: the rear axle as the tractrix of
the cutter path, the outline's swept hulls), against the field grown by :data:`FIELD_SLACK_M` with every
zone grown by :data:`ZONE_CLEARANCE_M`: half of the geofence's 0.5 m margin is kept for the tracking error,
and the body keeps that much from every zone, which the geofence cuts out whole. Only forward paths are
used besides that straight reverse: backing up is for short manoeuvres, and the mower sees least behind it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from backend.planning.footprint import outline, sweep
from backend.planning.geometry import straight
from backend.planning.headland import polygons_of
from backend.planning.route import Router
from backend.planning.turns import Manoeuvre, Pose
from backend.planning.types import PlanningError, PlanParams, Segment
from protocol.plan_format import Direction, PlanCollection, write_plan

FIELD_SLACK_M = 0.25
"""How far beyond the field's boundary the body may reach on the way back (the geofence allows 0.5 m)."""
ZONE_CLEARANCE_M = 0.25
"""How far the body keeps from every exclusion zone on the way back (the geofence allows touching)."""
WAYPOINT_SPACING_M = 4.0
MAX_PAIR_TRIES = 300
"""Pairs of waypoints tried for a way through two of them, the shortest straight-line detour first."""
BACK_OUT_M = (1.0, 2.0, 4.0, 8.0)
"""Lengths of the straight reverse a way may start with (the mower backs up slowly and sees least behind)."""
SEARCH_S = 15.0
"""How long the search for a way may take before it gives up (a way that exists is found in about a
second; one that does not can take long to rule out)."""
SPEED_MPS = 1.0
"""The speed the duration is estimated at (the mower drives the way at most at its mission speed)."""


@dataclass
class WayBack:
    """A planned way back, in the field's local metres."""

    plan: PlanCollection
    length_m: float
    target: Pose  # the cutter centre and body heading it ends in
    planning_seconds: float


def allowed_region(field: BaseGeometry) -> BaseGeometry:
    """Where the body may be on the way back: each part's outer boundary grown by :data:`FIELD_SLACK_M`,
    every zone grown by :data:`ZONE_CLEARANCE_M` and cut out."""
    parts = []
    for part in polygons_of(field):
        outer: BaseGeometry = Polygon(part.exterior).buffer(FIELD_SLACK_M, quad_segs=16)
        for hole in part.interiors:
            outer = outer.difference(Polygon(hole).buffer(ZONE_CLEARANCE_M, quad_segs=16))
        parts.extend(polygons_of(outer))
    return parts[0] if len(parts) == 1 else MultiPolygon(parts)


class WayPlanner:
    """Plans ways inside one field for one vehicle (``params``: its radius, cutter offset, body)."""

    def __init__(self, field: BaseGeometry, params: PlanParams, search_s: float = SEARCH_S) -> None:
        self.params = params
        self.deadline = time.monotonic() + search_s
        self.radius = params.turn_radius
        self.allowed = allowed_region(field)
        shapely.prepare(self.allowed)
        pts = outline(params)
        # every point of the body lies within `reach` of the cutter centre, whatever the pose
        reach = float(np.hypot(pts[:, 0] - params.reference_offset_m, pts[:, 1]).max())
        # and a disc of `inner` round it lies in the body: where the cutter centre may be at all
        cutter = shapely.Point(params.reference_offset_m, 0.0)
        body = Polygon(pts)
        inner = body.exterior.distance(cutter) if body.contains(cutter) else 0.0
        self.centre = self.allowed.buffer(-inner, quad_segs=16)
        shapely.prepare(self.centre)
        self.router = Router(
            self._fits,
            self.radius,
            self._rings(reach),
            spacing=WAYPOINT_SPACING_M,
            inside=self._inside,
            max_reverse=0.0,
        )

    def _inside(self, pts: np.ndarray) -> bool:
        return bool(shapely.contains_xy(self.centre, pts[:, 0], pts[:, 1]).all())

    def _rings(self, reach: float) -> list[np.ndarray]:
        """Rings the body fits on in any heading: the allowed region less ``reach`` (and a turn more)."""
        rings = []
        for inset in (reach + 0.05, reach + self.radius):
            for part in polygons_of(self.allowed.buffer(-inset, quad_segs=16)):
                rings += [np.asarray(r.coords) for r in (part.exterior, *part.interiors)]
        return rings

    def _fits(self, pts: np.ndarray) -> bool:
        """Whether the body, driven forward along the cutter path ``pts``, stays in the allowed region."""
        if len(pts) < 2:
            return self.pose_fits(Pose(float(pts[0, 0]), float(pts[0, 1]), 0.0))
        if not self.centre.contains(shapely.linestrings(pts)):
            return False  # the cutter centre itself comes too near the boundary: no sweep needed
        return (
            sweep([Segment(pts, "transit", "forward", False)], self.allowed, self.params, set()).violations
            == 0
        )

    def pose_fits(self, pose: Pose) -> bool:
        """Whether the body standing at ``pose`` (cutter centre, body heading) lies in the allowed region."""
        x, y, h = pose
        d = self.params.reference_offset_m
        c, s = math.cos(h), math.sin(h)
        rx, ry = x - d * c, y - d * s
        body = [(rx + c * px - s * py, ry + s * px + c * py) for px, py in outline(self.params)]
        return bool(self.allowed.buffer(1e-3).contains(Polygon(body)))

    def way(self, start: Pose, goal: Pose) -> Manoeuvre | None:
        """The way from ``start`` to ``goal``: direct or through one waypoint, from where the mower stands
        or after backing up straight a few metres; else the same through two waypoints. None: no way."""
        outs: list[tuple[tuple[np.ndarray, Direction] | None, Pose]] = [(None, start)]
        outs += self._backing_out(start)
        for two in (False, True):
            for back, pose in outs:
                if time.monotonic() > self.deadline:
                    return None
                m = self._two_waypoints(pose, goal) if two else self.router.connect(pose, goal, tries=60)
                if m is not None:
                    return m if back is None else Manoeuvre([back, *m.pieces])
        return None

    def _backing_out(self, start: Pose) -> list[tuple[tuple[np.ndarray, Direction], Pose]]:
        """Straight reverses that fit, from ``start``: how a mower that stopped facing the boundary or a
        zone, with no room to turn ahead of it, gets out (the body keeps its heading)."""
        x, y, h = start
        outs: list[tuple[tuple[np.ndarray, Direction], Pose]] = []
        for d in BACK_OUT_M:
            line = straight(x, y, h, -d)
            if not self._inside(line):
                break
            if sweep(
                [Segment(line, "transit", "reverse", False)], self.allowed, self.params, set()
            ).violations:
                break
            outs.append(((line, "reverse"), Pose(float(line[-1, 0]), float(line[-1, 1]), h)))
        return outs

    def _two_waypoints(self, start: Pose, goal: Pose) -> Manoeuvre | None:
        w = self.router.waypoints
        if len(w) < 2:
            return None
        d_start = np.hypot(w[:, 0] - start.x, w[:, 1] - start.y)
        d_goal = np.hypot(w[:, 0] - goal.x, w[:, 1] - goal.y)
        between = np.hypot(w[:, None, 0] - w[None, :, 0], w[:, None, 1] - w[None, :, 1])
        cost = d_start[:, None] + between + d_goal[None, :]
        np.fill_diagonal(cost, np.inf)
        legs: dict[tuple[int, int], Manoeuvre | None] = {}

        def leg(a: int, b: int, p: Pose, q: Pose) -> Manoeuvre | None:
            if (a, b) not in legs:
                legs[(a, b)] = self.router.direct(p, q)
            return legs[(a, b)]

        wp = [Pose(*map(float, row)) for row in w]
        order = np.argsort(cost, axis=None, kind="stable")[:MAX_PAIR_TRIES]
        for i, j in (divmod(int(k), len(w)) for k in order):
            if not math.isfinite(cost[i, j]) or time.monotonic() > self.deadline:
                break
            last = leg(j, -2, wp[j], goal)
            if last is None:
                continue
            first = leg(-1, i, start, wp[i])
            if first is None:
                continue
            middle = leg(i, j, wp[i], wp[j])
            if middle is not None:
                return Manoeuvre(first.pieces + middle.pieces + last.pieces)
        return None


def headings_to_try(preferred: float | None, arrival: float) -> list[float]:
    """The body headings a way may end in: the preferred one first (the first swath's), then the others;
    without a preference, eight compass directions, those nearest ``arrival`` (the bearing from the mower
    to the target, along which the way is shortest) first."""
    if preferred is None:
        eight = [k * math.pi / 4 for k in range(8)]
        return sorted(eight, key=lambda h: abs(math.remainder(h - arrival, 2 * math.pi)))
    return [preferred + k * math.pi / 2 for k in (0, 1, -1, 2)]


def plan_way_back(
    field: BaseGeometry,
    params: PlanParams,
    start: Pose,
    target: Sequence[float],
    heading: float | None = None,
    behind: float = 0.0,
) -> WayBack:
    """The way from ``start`` (cutter centre and body heading of the standing mower) to the cutter centre
    ``target``, ending in ``heading`` if the field allows it (else in another one: the first of
    :func:`headings_to_try` that has a way; without a heading, the first of them, nearest the bearing
    from the mower to the target, that has one). With ``behind`` the
    target is the point that far behind the cutter on the body's axis (the rear axle, ``behind`` = the
    cutter offset: where a mower's antenna stands and an idle mower's position is reported), so the cutter
    ends that far ahead of it in whichever heading. Raises :class:`PlanningError` saying why when there is
    none."""
    t0 = time.perf_counter()
    planner = WayPlanner(field, params)
    if not planner.pose_fits(start):
        raise PlanningError(
            "where the mower stands its body reaches out of the field or into an exclusion zone; "
            "drive it into the field by hand first"
        )
    tx, ty = float(target[0]), float(target[1])
    if math.hypot(tx - start.x, ty - start.y) < 0.3:
        raise PlanningError("the mower already stands at the target")
    arrival = math.atan2(ty - start.y, tx - start.x)
    goals = [
        Pose(tx + behind * math.cos(h), ty + behind * math.sin(h), h)
        for h in headings_to_try(heading, arrival)
    ]
    goals = [g for g in goals if planner.pose_fits(g)]
    if not goals:
        raise PlanningError(
            f"the mower's body does not fit inside the field at the target ({tx:.1f}, {ty:.1f}) m"
        )
    best = next(((m, goal) for goal in goals if (m := planner.way(start, goal)) is not None), None)
    if best is None:
        raise PlanningError(
            "no way inside the field from where the mower stands to the target: the field, its exclusion "
            f"zones and the turning radius of {planner.radius:.2f} m leave no room"
            + (f" (searched for {SEARCH_S:g} s)" if time.monotonic() > planner.deadline else "")
        )
    way, goal = best
    segments = [Segment(pts, "transit", direction, False) for pts, direction in way.pieces]
    length = way.length
    stats = {
        "path_length_m": round(length, 3),
        "cutting_length_m": 0.0,
        "swaths": 0,
        "turns": 0,
        "reversals": way.cusps,
        "est_duration_s": round(length / SPEED_MPS, 1),
        "cut_width_m": params.cut_width_m,
        "planned_turn_radius_m": planner.radius,
        "planning_seconds": round(time.perf_counter() - t0, 3),
    }
    plan = write_plan(segments, stats=stats)
    return WayBack(plan, length, goal, stats["planning_seconds"])
