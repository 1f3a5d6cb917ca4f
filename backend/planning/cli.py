"""`mowfleet plan FIELD.geojson --cut-width W --min-turn-radius R ...`: plan a field from the shell."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from shapely.geometry import shape
from shapely.geometry.base import BaseGeometry

from backend.fields.features import FileFeature
from backend.fields.formats import parse_geojson_bytes
from backend.fields.validation import GeometryError, validate_field_geometry
from backend.planning.requests import RequestError, auto_or, plan_request, request_params
from backend.planning.types import PATTERNS, PlanningError, PlanParams
from protocol.plan_format import Transform
from protocol.vehicle import ProfileError, load_vehicle


class BadInput(Exception):
    """Input the user must fix; printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line on stderr, exit 2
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


def _file_feature(path: str) -> FileFeature:
    """The file's first polygon, read as a field file is read for the API (points and lines left out)."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise BadInput(f"cannot read {path}: {exc.strerror}") from exc
    try:
        features = parse_geojson_bytes(raw)
    except GeometryError as exc:
        raise BadInput(f"{path}: {exc}") from exc
    if not features:
        raise BadInput(f"{path} holds no Polygon or MultiPolygon (points and lines are not fields)")
    return features[0]


def load_field(path: str, local: bool) -> tuple[BaseGeometry, Transform | None]:
    """Read the field; returns (geometry in local metres, transform back to the file's frame or None).

    WGS84 fields are checked as the API checks a field, and planned in the frame it would store; a field
    in local metres is checked by the planner's own input checks."""
    geometry = _file_feature(path).geometry
    if not local:
        try:
            valid = validate_field_geometry(geometry)
        except GeometryError as exc:
            raise BadInput(f"{path}: {exc} (for coordinates in metres, use --local)") from exc
        return valid.local, valid.frame.coords_to_wgs84
    if geometry.get("type") not in ("Polygon", "MultiPolygon"):
        raise BadInput(f"expected a Polygon or MultiPolygon, got {str(geometry.get('type'))[:40]!r}")
    try:
        return shape(geometry), None
    except Exception as exc:  # shapely raises several types for malformed coordinates
        raise BadInput(f"malformed {geometry.get('type')} coordinates: {exc}") from exc


def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
        options = {
            "pattern": args.pattern,
            "headland_passes": auto_or(args.headland_passes, int, "--headland-passes"),
            "angle_deg": auto_or(args.angle, float, "--angle"),
            "reverse_lead_m": args.reverse_lead,
        }
        if args.vehicle is not None:
            if args.cut_width is not None or args.min_turn_radius is not None:
                raise BadInput("give --vehicle or --cut-width and --min-turn-radius, not both")
            params = request_params(load_vehicle(args.vehicle), **options)
        elif args.cut_width is None or args.min_turn_radius is None:
            raise BadInput("--cut-width and --min-turn-radius are required (or a --vehicle profile file)")
        else:
            params = request_params(
                None,
                args.cut_width,
                args.min_turn_radius,
                reference_offset_m=args.reference_offset,
                **options,
            )
        field, back = load_field(args.field, args.local)
        plan = plan_request(field, params)
    except (BadInput, RequestError, ProfileError) as exc:
        print(f"mowfleet plan: {exc}", file=sys.stderr)
        return 2
    except PlanningError as exc:  # worded as the API words it
        print(f"mowfleet plan: cannot plan this field: {exc}", file=sys.stderr)
        return 2
    if args.out:
        Path(args.out).write_text(json.dumps(plan.to_feature_collection(back)))
    print(json.dumps(plan.stats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
