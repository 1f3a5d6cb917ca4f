"""Coverage path planning for GPS-RTK mowers (pure library: field polygon in local metres, plan out).

from backend.planning import PlanParams, plan_field, Plan, PlanningError
plan = plan_field(polygon, PlanParams(cut_width_m=1.2, min_turn_radius_m=2.77))
"""

from backend.planning.planner import plan_field
from backend.planning.types import Plan, PlanningError, PlanParams, Segment

__all__ = ["Plan", "PlanParams", "PlanningError", "Segment", "plan_field"]
