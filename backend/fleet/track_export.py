"""A mission's stored track as geometry to hand out: the track as driven in the plan format, the area its
cutter swept, and what of the field it missed, in WGS84 (docs/ARCHITECTURE.md)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from shapely.geometry import MultiPolygon, Polygon, mapping
from shapely.geometry.base import BaseGeometry
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import FieldRecord, MissionRecord, PlanRecord, TrackPoint
from backend.fields.frames import frame_of, to_local_geometry
from backend.fleet.coverage import footprint
from protocol.geo import LocalFrame
from protocol.plan_format import Direction, PlanCollection, PlanFeature, collection, plan_feature, properties

REVERSE_BELOW_MPS = -0.05  # a sample slower than this (signed) was driven in reverse
SIMPLIFY_M = 0.02
MIN_MISSED_M2 = 0.05  # slivers left between the simplified footprint and the field's edge are no miss


def track_rows(db: Session, mission_id: int) -> Sequence[Any]:
    """The mission's stored samples in driving order (boot by boot, then sequence)."""
    return db.execute(
        select(
            TrackPoint.lon,
            TrackPoint.lat,
            TrackPoint.x,
            TrackPoint.y,
            TrackPoint.cutting,
            TrackPoint.speed_mps,
            TrackPoint.t.label("at_s"),  # a Row has its own .t
            TrackPoint.boot,
            TrackPoint.battery_pct,
            TrackPoint.fuel_pct,
        )
        .where(TrackPoint.mission_id == mission_id)
        .order_by(TrackPoint.boot, TrackPoint.seq)
    ).all()


def track_collection(rows: Sequence[Any]) -> PlanCollection:
    """The track as driven, in the plan format: runs split where cutting or direction changes."""
    features: list[tuple[tuple[bool, Direction], list[list[float]]]] = []
    run: list[list[float]] = []
    key: tuple[bool, Direction] | None = None
    for r in rows:
        direction: Direction = "reverse" if r.speed_mps < REVERSE_BELOW_MPS else "forward"
        k = (bool(r.cutting), direction)
        if key is not None and k != key:
            if len(run) > 1:
                features.append((key, run))
            run = run[-1:]
        key = k
        run.append([r.lon, r.lat])
    if key is not None and len(run) > 1:
        features.append((key, run))
    return collection(
        [
            plan_feature(i, "swath" if cut else "transit", d, cut, coords)
            for i, ((cut, d), coords) in enumerate(features)
        ],
        {"points": len(rows)},
    )


def run_name(feature: PlanFeature, index: int) -> str:
    """A run's name where a format has names (KML placemarks): its sequence, kind and direction."""
    seq, kind, direction, _cutting = properties(feature, index)
    return f"{seq} {kind} {direction}"


@dataclass(frozen=True)
class MissionTrack:
    """What the coverage of a mission is computed from: its field (stored and in local metres), the plan's
    cutting width and the stored track."""

    field: FieldRecord
    frame: LocalFrame
    local_field: Polygon | MultiPolygon
    cut_width_m: float
    rows: Sequence[Any]


def load_track(db: Session, mission: MissionRecord) -> MissionTrack:
    """The mission's field, cutting width and track, read from the database."""
    plan = db.get(PlanRecord, mission.plan_id)
    assert plan is not None  # a mission's plan is kept while the mission is
    field = plan.field
    frame = frame_of(field.origin_lon, field.origin_lat)
    return MissionTrack(
        field=field,
        frame=frame,
        local_field=to_local_geometry(field.geometry, frame),
        cut_width_m=float(plan.params["cut_width_m"]),
        rows=track_rows(db, mission.id),
    )


def mowed_area(track: MissionTrack) -> BaseGeometry:
    """The swept cutter footprint of the located samples, within the field (local metres)."""
    located = [r for r in track.rows if r.x is not None]
    mowed = footprint([(r.x, r.y) for r in located], [bool(r.cutting) for r in located], track.cut_width_m)
    return mowed.intersection(track.local_field).simplify(SIMPLIFY_M)


def missed_area(local_field: BaseGeometry, mowed: BaseGeometry) -> BaseGeometry:
    """The field (its holes left out) less what was mowed, without the slivers at its edge."""
    left = local_field.difference(mowed)
    parts = [
        p for p in getattr(left, "geoms", [left]) if p.geom_type == "Polygon" and p.area >= MIN_MISSED_M2
    ]
    return MultiPolygon(parts).simplify(SIMPLIFY_M) if parts else MultiPolygon()


def wgs84_geometry(shape: BaseGeometry, frame: LocalFrame) -> dict[str, Any]:
    """An area in local metres as a GeoJSON geometry in WGS84; nothing as an empty MultiPolygon."""

    def conv(obj: Any) -> Any:
        if isinstance(obj[0], int | float):
            return list(frame.to_wgs84(obj[0], obj[1]))
        return [conv(o) for o in obj]

    geom = mapping(shape)
    coords = geom.get("coordinates", [])
    if geom["type"] == "GeometryCollection" or not coords:
        return {"type": "MultiPolygon", "coordinates": []}
    return {"type": geom["type"], "coordinates": conv(coords)}


def coverage_feature(
    mission_id: int,
    part: str,
    covered_fraction: float,
    track: MissionTrack,
    mowed: BaseGeometry,
    shape: BaseGeometry,
) -> dict[str, Any]:
    """The mowed or missed area as a GeoJSON Feature in WGS84, with the figures of both."""
    return {
        "type": "Feature",
        "properties": {
            "mission_id": mission_id,
            "part": part,
            "covered_fraction": covered_fraction,
            "mowed_area_m2": mowed.area,
            "missed_area_m2": max(0.0, track.local_field.area - mowed.area),
            "area_m2": shape.area,
            "field_area_m2": track.field.area_m2,
        },
        "geometry": wgs84_geometry(shape, track.frame),
    }
