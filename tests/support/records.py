"""Records the REST tests start from: a rectangle field in WGS84 and mowers as the fleet service stores
them when their status comes in (that path is tested over Zenoh in tests/fleet)."""

from __future__ import annotations

from backend.db.models import MowerRecord
from protocol.geo import LocalFrame
from protocol.vehicle import VehicleProfile

FRAME = LocalFrame(8.54, 47.37)


def rect(w: float, h: float) -> dict:
    """A w x h m rectangle with its south-west corner at :data:`FRAME`'s origin, as a GeoJSON Polygon."""
    ring = FRAME.coords_to_wgs84([(0, 0), (w, 0), (w, h), (0, h), (0, 0)])
    return {"type": "Polygon", "coordinates": [[list(p) for p in ring]]}


def announce(app, mower_id: str, vehicle: VehicleProfile | None = VehicleProfile()) -> None:
    """An approved mower that announced ``vehicle`` (None: no profile yet)."""
    with app.state.session_factory() as db:
        db.add(
            MowerRecord(id=mower_id, name=mower_id, approved=True, vehicle=vehicle.api() if vehicle else None)
        )
        db.commit()
