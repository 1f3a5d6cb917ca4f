"""Fields for the planner's benchmark: the sample fields the planner is tested on (fairways and lawns, in
backend/planning/sample_fields.py) and real boundaries nobody on the team drew: Fields2Cover's test parcels
(``tests/data/fields``, see its README), projected into local metres."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from shapely import wkt
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from backend.planning.sample_fields import FAIRWAYS, LAWNS, SEAMS
from protocol.geo import LocalFrame

__all__ = ["FAIRWAYS", "LAWNS", "REAL", "SEAMS"]

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "fields"


def _wkt_local(name: str) -> Polygon:
    geom: BaseGeometry = wkt.loads((DATA / name).read_text())
    c = geom.centroid
    frame = LocalFrame(c.x, c.y)
    return Polygon(frame.coords_to_local(list(geom.exterior.coords)))


def f2c_nl_188() -> Polygon:
    """Fields2Cover's Dutch parcel nl_field_188: 22 vertices, an L with notches."""
    return _wkt_local("nl_field_188.wkt")


def f2c_ee_103() -> Polygon:
    """Fields2Cover's Estonian parcel ee_field_103: 290 vertices traced along a curved edge."""
    return _wkt_local("ee_field_103.wkt")


REAL: dict[str, Callable[[], Polygon]] = {
    "F2C nl_field_188": f2c_nl_188,
    "F2C ee_field_103": f2c_ee_103,
}
