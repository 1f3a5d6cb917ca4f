"""Coverage path planning for GPS-RTK mowers: a pure library, field polygon in local metres in, plan out.

    from backend.planning import PlanParams, plan_field, Plan, PlanningError
    plan = plan_field(polygon, PlanParams(cut_width_m=1.2, min_turn_radius_m=2.77))
    plan.segments                      # driving order: coords, kind, direction, cutting
    plan.stats                         # figures (path length, missed fraction, ...)
    plan.to_feature_collection(frame.coords_to_wgs84)

Conventions: x east, y north, metres. ``angle_deg`` is the swath bearing, degrees clockwise from north
(0: swaths run north-south, 90: east-west), which is the angle gamma of the seed paper's eq. (4).
Holes of the polygon are exclusion zones.

Pipeline, one small module per stage:

- :mod:`.validate`  input checks with messages that say what is wrong and where
- :mod:`.footprint` the whole body, not only the deck, kept in the field (the field shrunk to fit)
- :mod:`.angle`     swath angle ranking by a cheap estimate of the pattern's time
- :mod:`.geometry`  the regional frame of eq. (4), sampled arcs
- :mod:`.headland`  drivable headland loops (curvature >= R) along the boundary and around obstacles
- :mod:`.swaths`    swath lines x' = kW crossed with the boundary lines, eqs. (5)-(6)
- :mod:`.decompose` boustrophedon cells (the paper's split of polygons with angles over 180 degrees)
- :mod:`.patterns`  the paper's round trip with S-shifts; boustrophedon with row skipping
- :mod:`.turns`     S-shift, Dubins, three-point turn
- :mod:`.route`     the route stage: cell order, headland loops, transits inside the field, hops between parts
- :mod:`.objective` the score by which planned angles and patterns are compared
- :mod:`.detours`   detours from the last headland pass into the corners it leaves uncut
- :mod:`.cleanup`   the last stage: passes over what the plan left uncut, and what stays uncut and why
- :mod:`.timing`    how long the onboard follower takes to drive a plan (``est_duration_s``)
- :mod:`.metrics`   coverage sweep and the hard-constraint checks
- :mod:`.planner`   runs the stages per part and the search over patterns and angles (:func:`plan_field`);
  :mod:`.parallel` plans a large field's second angle in a worker; :mod:`.cli` the ``mowfleet plan`` command
"""

from backend.planning.planner import plan_field
from backend.planning.types import Plan, PlanningError, PlanParams, Segment

__all__ = ["Plan", "PlanParams", "PlanningError", "Segment", "plan_field"]
