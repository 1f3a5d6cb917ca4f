"""`mowfleet plan FIELD.geojson --cut-width W --min-turn-radius R ...`: plan a field from the shell."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, TypeVar

from shapely.geometry import MultiPolygon, Polygon, shape
from shapely.geometry.base import BaseGeometry

from backend.planning.planner import plan_field
from backend.planning.types import PATTERNS, PlanningError, PlanParams
from backend.planning.vehicle import plan_params
from protocol.plan_format import Transform
from protocol.vehicle import ProfileError, load_vehicle

T = TypeVar("T", int, float)


class BadInput(Exception):
    """Input the user must fix; printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line on stderr, exit 2
        raise BadInput(message)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mowfleet plan", description="Plan a coverage path for a field.")
    p.add_argument("field", help="GeoJSON Feature, FeatureCollection (first feature) or geometry")
    p.add_argument("--cut-width", type=float, help="cutting width W in metres")
    p.add_argument("--min-turn-radius", type=float, help="minimum turning radius R in metres")
    p.add_argument(
        "--vehicle",
        type=Path,
        help="a vehicle profile file (the mower's TOML or JSON, see `mower-agent run --config`) in place of "
        "--cut-width and --min-turn-radius: the plan keeps its whole body in the field",
    )
    p.add_argument("--local", action="store_true", help="coordinates are local metres, not WGS84 lon/lat")
    p.add_argument("--pattern", default="auto", choices=PATTERNS)
    p.add_argument("--headland-passes", default="auto", help="number of headland passes, or auto")
    p.add_argument("--angle", default="auto", help="swath bearing in degrees clockwise from north, or auto")
    p.add_argument(
        "--reference-offset",
        type=float,
        default=PlanParams.reference_offset_m,
        help="how far the planned point (the cutter) is ahead of the rear axle, m (default 0.8)",
    )
    p.add_argument(
        "--reverse-lead",
        type=float,
        default=PlanParams.reverse_lead_m,
        help="straight backed up before each reverse S-shift, m",
    )
    p.add_argument("--out", help="write the plan (GeoJSON FeatureCollection) here")
    return p


def _geometry(doc: object) -> dict[str, Any]:
    if not isinstance(doc, dict):
        raise BadInput("GeoJSON must be an object")
    kind = doc.get("type")
    if kind == "FeatureCollection":
        feats = doc.get("features") or []
        if not feats:
            raise BadInput("FeatureCollection has no features")
        return _geometry(feats[0])
    if kind == "Feature":
        geom = doc.get("geometry")
        if not geom:
            raise BadInput("Feature has no geometry")
        if not isinstance(geom, dict):
            raise BadInput("a Feature's geometry must be an object")
        return geom
    if kind in ("Polygon", "MultiPolygon"):
        return doc
    raise BadInput(f"expected a Polygon or MultiPolygon, got GeoJSON type {kind!r}")


def load_field(path: str, local: bool) -> tuple[BaseGeometry, Transform | None]:
    """Read the field; returns (geometry in local metres, transform back to the file's frame or None)."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise BadInput(f"cannot read {path}: {exc.strerror}") from exc
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        where = f"line {exc.lineno}, column {exc.colno}"
        raise BadInput(f"{path} is not valid JSON: {exc.msg} at {where}") from exc
    geom = _geometry(doc)
    if geom.get("type") not in ("Polygon", "MultiPolygon"):
        raise BadInput(f"expected a Polygon or MultiPolygon, got {geom.get('type')!r}")
    try:
        g: BaseGeometry = shape(geom)
    except Exception as exc:  # shapely raises several types for malformed coordinates
        raise BadInput(f"malformed {geom.get('type')} coordinates: {exc}") from exc
    assert isinstance(g, Polygon | MultiPolygon)  # the two types checked above
    if local:
        return g, None
    from protocol.geo import LocalFrame

    lon0, lat0 = g.exterior.coords[0] if isinstance(g, Polygon) else g.geoms[0].exterior.coords[0]
    if not (-180 <= lon0 <= 180 and -90 <= lat0 <= 90):
        raise BadInput(
            f"first vertex ({lon0:g}, {lat0:g}) is not a WGS84 lon/lat; use --local for coordinates in metres"
        )
    frame = LocalFrame(lon0, lat0)
    import shapely

    return shapely.transform(g, lambda xy: __import__("numpy").asarray(frame.coords_to_local(xy))), (
        frame.coords_to_wgs84
    )


def _auto_or(value: str, cast: Callable[[str], T], name: str) -> T | None:
    if value == "auto":
        return None
    try:
        out = cast(value)
    except ValueError as exc:
        raise BadInput(f"--{name} must be a number or auto, got {value!r}") from exc
    if isinstance(out, float) and not math.isfinite(out):
        raise BadInput(f"--{name} must be finite, got {value!r}")
    return out


def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
        options = {
            "pattern": args.pattern,
            "headland_passes": _auto_or(args.headland_passes, int, "headland-passes"),
            "angle_deg": _auto_or(args.angle, float, "angle"),
            "reverse_lead_m": args.reverse_lead,
        }
        if args.vehicle is not None:
            if args.cut_width is not None or args.min_turn_radius is not None:
                raise BadInput("give --vehicle or --cut-width and --min-turn-radius, not both")
            params = plan_params(load_vehicle(args.vehicle), **options)
        elif args.cut_width is None or args.min_turn_radius is None:
            raise BadInput("--cut-width and --min-turn-radius are required (or a --vehicle profile file)")
        else:
            params = PlanParams(
                cut_width_m=args.cut_width,
                min_turn_radius_m=args.min_turn_radius,
                reference_offset_m=args.reference_offset,
                **options,
            )
        field, back = load_field(args.field, args.local)
        plan = plan_field(field, params)
    except (BadInput, PlanningError, ProfileError) as exc:
        print(f"mowfleet plan: {exc}", file=sys.stderr)
        return 2
    if args.out:
        Path(args.out).write_text(json.dumps(plan.to_feature_collection(back)))
    print(json.dumps(plan.stats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
