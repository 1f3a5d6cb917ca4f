"""Does a plan fit its field? The footprint check of ``mower-agent simulate PLAN --field FIELD``.

A plan is the cutter centre's path, and its footprint is that path grown by half the cutting width with
round ends: what the planner keeps inside the field and out of every exclusion zone. A plan whose footprint
leaves the field, or enters a zone, by more than ``tolerance_m`` (the planner's own 1 mm) is refused before
anything drives it; the first offending segment is named. A transit marked ``leaves_field`` (the hop between
the parts of a multi-part field) is allowed out.
"""

from __future__ import annotations

from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry

from onboard_agent.plan import Plan
from onboard_agent.safety import exclusion_zones


def footprint_problem(
    plan: Plan, field: BaseGeometry, cut_width_m: float, tolerance_m: float = 1e-3
) -> str | None:
    """What is wrong with the plan's footprint in ``field`` (local metres), or ``None`` if it fits."""
    zones = exclusion_zones(field)
    outline = field.buffer(tolerance_m)
    for i, seg in enumerate(plan.segments):
        if seg.leaves_field:
            continue  # a hop between the parts of the field, allowed out of it
        path = LineString(seg.points) if len(seg.points) > 1 else Point(seg.points[0])
        footprint = path.buffer(cut_width_m / 2.0)
        out = footprint.difference(outline)
        if out.is_empty:
            continue
        where = f"segment {i} ({seg.kind}, seq {seg.seq})"
        c = out.centroid
        for zone in zones:
            if zone.buffer(-tolerance_m).intersects(footprint):
                overlap = footprint.intersection(zone).area
                return (
                    f"{where} enters the exclusion zone at {_xy(zone.centroid)} "
                    f"({overlap:.2f} m2 of a {cut_width_m:g} m cut)"
                )
        hull = Polygon(field.exterior) if isinstance(field, Polygon) else field
        reach = max(Point(p).distance(hull) for p in _coords(out))
        return f"{where} leaves the field by {reach:.2f} m near {_xy(c)}"
    return None


def _xy(p: Point) -> str:
    return f"{round(p.x, 1) + 0.0:.1f}, {round(p.y, 1) + 0.0:.1f}"  # + 0.0: no "-0.0"


def _coords(geom: BaseGeometry) -> list[tuple[float, float]]:
    polys = getattr(geom, "geoms", [geom])
    return [(xy[0], xy[1]) for p in polys if isinstance(p, Polygon) for xy in p.exterior.coords]
