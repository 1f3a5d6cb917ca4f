"""Loading a plan GeoJSON (the shared plan and track format) into local-metre segments and legs.

A plan is a FeatureCollection of LineStrings in driving order, each with ``seq``, ``kind``
(swath|headland|turn|transit), ``direction`` (forward|reverse) and ``cutting``; the format and its checks are
:mod:`protocol.plan_format`. Coordinates are local metres
(``local=True``) or WGS84 lon/lat; WGS84 plans are projected into the field's local frame, whose origin is the
top-level ``"origin": [lon, lat]`` if present, else the plan's first coordinate.

A transit with ``"leaves_field": true`` (the hop between the parts of a multi-part field) may leave the
field: the geofence allows exactly its corridor. No other segment may carry it.

A *leg* is a maximal run of consecutive segments with the same driving direction: the trackers follow a leg
as one continuous polyline (so they look ahead across a swath-to-turn joint) and a change of direction
between legs is a cusp, where the vehicle stops and reverses.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from dataclasses import field as dc_field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import shape
from shapely.geometry.base import BaseGeometry

from protocol.geo import LocalFrame
from protocol.plan_format import Kind, PlanFormatError, properties, read_plan
from protocol.vehicle import tractrix

FORWARD = 1
REVERSE = -1
_DIRECTIONS = {"forward": FORWARD, "reverse": REVERSE}


class PlanError(ValueError):
    """A plan that cannot be driven; the message says what is wrong and where."""


@dataclass(frozen=True)
class PlanSegment:
    """One plan feature in local metres. ``direction`` is +1 (forward) or -1 (reverse)."""

    seq: int
    kind: Kind
    direction: int
    cutting: bool
    points: np.ndarray  # (N, 2), driving order
    nominal_length: float | None = None  # the length progress counts (a derived path keeps its source's)
    leaves_field: bool = False  # a transit allowed out of the field (between the parts of a field)
    cleanup: bool = False  # a pass of the planner's cleanup stage (a corner, a wedge) or the way to one

    @property
    def length(self) -> float:
        if self.nominal_length is not None:
            return self.nominal_length
        return float(np.sum(np.hypot(*np.diff(self.points, axis=0).T)))


@dataclass(frozen=True)
class Leg:
    """Consecutive segments driven in one direction, concatenated into one polyline."""

    direction: int
    segment_indices: tuple[int, ...]  # into Plan.segments
    points: np.ndarray  # (N, 2) without repeated joints
    edge_segment: np.ndarray  # (N-1,) plan segment index of each edge


@dataclass
class Plan:
    segments: list[PlanSegment]
    frame: LocalFrame | None = None  # None for a plan given in local metres
    field: BaseGeometry | None = None  # the field polygon in local metres, if the plan carries one
    stats: dict[str, Any] = dc_field(default_factory=dict)

    @property
    def local(self) -> bool:
        return self.frame is None

    def legs(self) -> list[Leg]:
        return build_legs(self.segments)

    @property
    def length(self) -> float:
        return sum(s.length for s in self.segments)


def _clean_points(coords: list[list[float]], where: str) -> np.ndarray:
    """The (N, 2) local points of checked coordinates, without repeated points."""
    arr = np.asarray([c[:2] for c in coords], dtype=float)
    keep = np.ones(len(arr), dtype=bool)
    keep[1:] = np.hypot(*np.diff(arr, axis=0).T) > 1e-9
    arr = arr[keep]
    if len(arr) < 2:
        raise PlanError(f"{where}: LineString has zero length")
    return arr


def plan_from_geojson(doc: Mapping[str, Any], local: bool) -> Plan:
    """Build a :class:`Plan` from a parsed plan GeoJSON document (checked by :func:`read_plan`)."""
    try:
        checked = read_plan(doc)
    except PlanFormatError as exc:
        raise PlanError(str(exc)) from None
    features = checked["features"]

    frame: LocalFrame | None = None
    if not local:
        origin = checked.get("origin") or features[0]["geometry"]["coordinates"][0]
        frame = LocalFrame(float(origin[0]), float(origin[1]))

    segments: list[PlanSegment] = []
    for i, feat in enumerate(features):
        seq, kind, direction, cutting = properties(feat, i)
        pts = _clean_points(feat["geometry"]["coordinates"], f"feature {i}")
        if frame is not None:
            pts = np.asarray(frame.coords_to_local(pts), dtype=float)
        props = feat.get("properties") or {}
        segments.append(
            PlanSegment(
                seq=seq,
                kind=kind,
                direction=_DIRECTIONS[direction],
                cutting=cutting,
                points=pts,
                leaves_field=props.get("leaves_field", False) is True,
                cleanup=props.get("cleanup", False) is True,
            )
        )

    field_geom = None
    if doc.get("field") is not None:
        field_geom = load_field(doc["field"], frame)
    return Plan(segments=segments, frame=frame, field=field_geom, stats=dict(checked.get("stats") or {}))


def load_field(doc: Mapping[str, Any], frame: LocalFrame | None) -> BaseGeometry:
    """A field polygon from a GeoJSON Feature, FeatureCollection (first feature) or geometry, local metres."""
    if doc.get("type") == "FeatureCollection":
        if not doc.get("features"):
            raise PlanError("field: empty FeatureCollection")
        doc = doc["features"][0]
    if doc.get("type") == "Feature":
        doc = doc.get("geometry") or {}
    try:
        geom = shape(dict(doc))
    except Exception as exc:  # shapely raises several types for malformed geometry
        raise PlanError(f"field: not a GeoJSON geometry: {exc}") from exc
    if geom.geom_type not in ("Polygon", "MultiPolygon"):
        raise PlanError(f"field: expected a Polygon or MultiPolygon, got {geom.geom_type}")
    if frame is not None:
        geom = shapely.transform(geom, lambda c: np.column_stack(frame.to_local(c[:, 0], c[:, 1])))
    if not geom.is_valid:
        geom = geom.buffer(0)
    return geom


def load_plan(source: str | Path | Mapping[str, Any], local: bool = False) -> Plan:
    """Load a plan from a file path or an already parsed GeoJSON mapping."""
    if isinstance(source, Mapping):
        return plan_from_geojson(source, local)
    path = Path(source)
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise PlanError(f"{path}: cannot read: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise PlanError(f"{path}: not JSON: {exc}") from exc
    return plan_from_geojson(doc, local)


def rear_axle_plan(plan: Plan, cutter_offset: float, step: float = 0.05) -> Plan:
    """The path the rear axle must drive so that the cutter centre drives the plan.

    A plan is the cutter centre's path (its footprint, buffered by W/2, is what the planner keeps inside the
    field), while the trackers steer the rear axle (the leading axle in reverse, as the paper's law needs).
    The cutter sits ``d = cutter_offset`` ahead of the rear axle on the body axis, and the rear axle moves
    along that axis, so the rear axle is the tractrix of the cutter path (the point dragged by it at distance
    ``d``)::

        r = c - d b,   b = (c - r) / |c - r|,   r' parallel to b                                    (T1)

    Forward, the cutter leads: (T1) is integrated along the leg from the body heading the vehicle has at its
    start (that of the previous leg's end, so the path stays continuous at a cusp). In reverse the cutter
    trails and (T1) is stable only against the direction of travel: it is integrated from the leg's end
    backwards, ending aligned with the plan. Where a reverse leg starts on a curve (a cusp followed directly
    by an S-shift) its exact start pose differs from the pose the vehicle stops in; the tracker closes that
    gap. On a straight line (T1) is the plan shifted by ``d`` along the body.
    """
    if cutter_offset == 0.0:
        return plan
    out: list[PlanSegment] = []
    body = None  # body heading (unit vector) at the end of the previous leg
    for leg in build_legs(plan.segments):
        pieces = [plan.segments[k].points for k in leg.segment_indices]
        cutter = np.vstack([pieces[0][:1]] + [p[1:] for p in pieces])
        joints = np.concatenate(([0.0], np.cumsum([_polyline_length(p) for p in pieces])))
        if leg.direction > 0:
            if body is None:
                body = _unit(cutter[1] - cutter[0])
            rear, station = tractrix(cutter, cutter_offset, body, step)
        else:
            rear, station = tractrix(cutter[::-1], cutter_offset, _unit(cutter[-2] - cutter[-1]), step)
            rear, station = rear[::-1], joints[-1] - station[::-1]
        body = _unit(cutter[-1] - rear[-1])
        for j, k in enumerate(leg.segment_indices):
            seg = plan.segments[k]
            eps = 1e-9 * max(1.0, joints[-1])
            pts = rear[(station >= joints[j] - eps) & (station <= joints[j + 1] + eps)]
            out.append(
                PlanSegment(
                    seg.seq,
                    seg.kind,
                    seg.direction,
                    seg.cutting,
                    _simplify(pts),
                    seg.length,
                    seg.leaves_field,
                    seg.cleanup,
                )
            )
    return Plan(segments=out, frame=plan.frame, field=plan.field, stats=plan.stats)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.hypot(v[0], v[1])), 1e-12)


def _polyline_length(p: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T)))


def _simplify(pts: np.ndarray, tolerance: float = 1e-4) -> np.ndarray:
    """Drops the points of straight runs (within ``tolerance`` metres), keeping the ends."""
    if len(pts) <= 2:
        return pts
    simple = np.asarray(shapely.LineString(pts).simplify(tolerance, preserve_topology=False).coords)
    return simple if len(simple) >= 2 else pts[[0, -1]]


def build_legs(segments: list[PlanSegment]) -> list[Leg]:
    """Group consecutive same-direction segments into legs (direction changes are cusps)."""
    legs: list[Leg] = []
    start = 0
    for i in range(1, len(segments) + 1):
        if i == len(segments) or segments[i].direction != segments[start].direction:
            legs.append(_make_leg(segments, list(range(start, i))))
            start = i
    return legs


def _make_leg(segments: list[PlanSegment], idx: list[int]) -> Leg:
    pts: list[np.ndarray] = []
    owner: list[np.ndarray] = []
    for k in idx:
        p = segments[k].points
        # a repeated joint is dropped; a gap is bridged by a straight edge owned by the later segment
        if pts and math.dist(pts[-1][-1], p[0]) < 1e-6:
            p = p[1:]
        if len(p) == 0:
            continue
        n_edges = len(p) if pts else len(p) - 1
        pts.append(p)
        owner.append(np.full(n_edges, k, dtype=int))
    points = np.vstack(pts)
    edges = np.concatenate(owner)
    return Leg(segments[idx[0]].direction, tuple(idx), points, edges)
