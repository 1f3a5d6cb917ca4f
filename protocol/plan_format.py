"""The plan and track format (GeoJSON FeatureCollection), shared by the planner, the API and the mower.

A plan is a FeatureCollection of LineStrings in driving order. Each feature's properties:

- ``seq`` (int): its place in the driving order;
- ``kind``: ``swath`` | ``headland`` | ``turn`` | ``transit``;
- ``direction``: ``forward`` | ``reverse`` (the direction of travel along the coordinates);
- ``cutting`` (bool): whether the blade cuts on it;
- ``leaves_field`` (optional, true): a transit between the parts of a multi-part field, which may leave
  the field (only a transit that does not cut may carry it);
- ``cleanup`` (optional, true): a pass of the planner's cleanup stage, or the way to one.

The collection's ``stats`` member repeats the plan's figures; a plan sent to a mower may also carry
``field`` (the field polygon) and ``origin`` (``[lon, lat]`` of the local frame). Coordinates are local
metres or WGS84 lon/lat. Other members and properties are kept as they are.

:func:`plan_feature` and :func:`write_plan` are the writers; :func:`read_plan` is the reader, which checks
every feature and says which one is wrong and how. The types are ``TypedDict`` s: a plan is plain JSON in
memory, in the database and on the wire, and validation returns it unchanged (numbers keep their type).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Annotated, Any, Literal, NotRequired, Protocol, get_args

from pydantic import AfterValidator, ConfigDict, Field, TypeAdapter, ValidationError, with_config
from typing_extensions import TypedDict  # pydantic needs this one on Python < 3.12

Kind = Literal["swath", "headland", "turn", "transit"]
Direction = Literal["forward", "reverse"]
KINDS: tuple[str, ...] = get_args(Kind)
DIRECTIONS: tuple[str, ...] = get_args(Direction)

# a number keeps its JSON type (an integer stays an integer), so a plan re-encodes to the same bytes
Number = Annotated[int | float, Field(allow_inf_nan=False)]


def _finite(position: list[int | float]) -> list[int | float]:
    if not all(math.isfinite(c) for c in position):
        raise ValueError("coordinates must be finite")
    return position


Position = Annotated[list[Number], Field(min_length=2), AfterValidator(_finite)]


def _drivable(coords: list[list[int | float]]) -> list[list[int | float]]:
    if len(coords) < 2:
        raise ValueError("a LineString needs at least two [x, y] positions")
    return coords


class PlanFormatError(ValueError):
    """A document that is not a plan in this format; the message names the feature and what is wrong."""


@with_config(ConfigDict(extra="allow"))
class LineString(TypedDict):
    type: Literal["LineString"]
    coordinates: Annotated[list[Position], AfterValidator(_drivable)]


@with_config(ConfigDict(extra="allow"))
class PlanProperties(TypedDict):
    """A feature's properties. A hand-written plan may leave out the first four: the reader then takes
    ``seq`` = its index, ``kind`` = swath, ``direction`` = forward and ``cutting`` = whether the kind cuts
    (swath and headland do)."""

    seq: NotRequired[int]
    kind: NotRequired[Kind]
    direction: NotRequired[Direction]
    cutting: NotRequired[bool]
    leaves_field: NotRequired[bool]
    cleanup: NotRequired[bool]


@with_config(ConfigDict(extra="allow"))
class PlanFeature(TypedDict):
    type: NotRequired[Literal["Feature"]]
    geometry: LineString
    properties: NotRequired[PlanProperties | None]


@with_config(ConfigDict(extra="allow"))
class UnmowedRegion(TypedDict):
    area_m2: Number
    reason: str
    at: NotRequired[Position]


@with_config(ConfigDict(extra="allow"))
class PlanStats(TypedDict):
    """The plan's figures (all optional here: a track or a hand-written plan carries few of them)."""

    path_length_m: NotRequired[Number]
    cutting_length_m: NotRequired[Number]
    swaths: NotRequired[int]
    turns: NotRequired[int]
    reversals: NotRequired[int]
    est_duration_s: NotRequired[Number]
    predicted_missed_fraction: NotRequired[Number]
    angle_deg: NotRequired[Number | None]
    planning_seconds: NotRequired[Number]
    cut_width_m: NotRequired[Number]
    planned_turn_radius_m: NotRequired[Number]
    cleanup_from_seq: NotRequired[int | None]
    unmowed_regions: NotRequired[list[UnmowedRegion]]


@with_config(ConfigDict(extra="allow"))
class PlanCollection(TypedDict):
    type: Literal["FeatureCollection"]
    features: list[PlanFeature]  # a plan to drive has at least one (:func:`read_plan` checks)
    stats: NotRequired[PlanStats]
    origin: NotRequired[Position | None]  # [lon, lat] of the local frame of a WGS84 plan


PLAN_ADAPTER: TypeAdapter[PlanCollection] = TypeAdapter(PlanCollection)


_UNION_MEMBERS = frozenset({"int", "float", "PlanProperties", "list[...]", "none"})


def _explain(exc: ValidationError) -> str:
    """The first error, as ``feature N: properties.kind: ...``."""
    first = exc.errors()[0]
    loc = list(first.get("loc", ()))
    where = "plan"
    if len(loc) >= 2 and loc[0] == "features" and isinstance(loc[1], int):
        where, loc = f"feature {loc[1]}", loc[2:]
    msg = str(first.get("msg", "invalid")).removeprefix("Value error, ")
    if loc and loc[-1] in ("int", "float"):  # a number of either JSON type: one message, not two
        msg = "Input should be a finite number"
    path = ".".join(str(p) for p in loc if str(p) not in _UNION_MEMBERS)
    if first.get("type") == "literal_error" and path.endswith("type"):
        msg = f"{msg} (a plan is a FeatureCollection of LineStrings)"
    return f"{where}: {path}: {msg}" if path else f"{where}: {msg}"


def read_plan(doc: Any) -> PlanCollection:
    """The plan ``doc`` (parsed JSON), checked against the format; raises :class:`PlanFormatError`."""
    if not isinstance(doc, Mapping) or doc.get("type") != "FeatureCollection":
        raise PlanFormatError("plan: expected a GeoJSON FeatureCollection")
    try:
        plan = PLAN_ADAPTER.validate_python(doc)
    except ValidationError as exc:
        raise PlanFormatError(_explain(exc)) from None
    if not plan["features"]:
        raise PlanFormatError("plan: the FeatureCollection has no features")
    for i, feat in enumerate(plan["features"]):
        props = feat.get("properties") or {}
        if props.get("leaves_field") and (props.get("kind", "swath") != "transit" or props.get("cutting")):
            raise PlanFormatError(f"feature {i}: only a transit that does not cut may leave the field")
    return plan


def properties(feature: PlanFeature, index: int) -> tuple[int, Kind, Direction, bool]:
    """``(seq, kind, direction, cutting)`` of a feature read by :func:`read_plan`, defaults filled in."""
    props = feature.get("properties") or {}
    kind = props.get("kind", "swath")
    return (
        props.get("seq", index),
        kind,
        props.get("direction", "forward"),
        props.get("cutting", kind in ("swath", "headland")),
    )


Coords = Sequence[Sequence[float]]
Transform = Callable[[Coords], Coords]


def plan_feature(
    seq: int,
    kind: Kind,
    direction: Direction,
    cutting: bool,
    coordinates: Iterable[Iterable[float]],
    *,
    leaves_field: bool = False,
    cleanup: bool = False,
    **extra: Any,
) -> PlanFeature:
    """One feature; ``leaves_field`` and ``cleanup`` are written only when true; ``extra`` properties
    (a track's ``plan_seq``, ``t_start_s``) follow the format's own."""
    props: PlanProperties = {"seq": seq, "kind": kind, "direction": direction, "cutting": bool(cutting)}
    if leaves_field:
        props["leaves_field"] = True
    if cleanup:
        props["cleanup"] = True
    props.update(extra)  # type: ignore[typeddict-item]
    coords = [list(c) for c in coordinates]
    return {"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords}, "properties": props}


class SegmentLike(Protocol):
    """What :func:`write_plan` needs of a piece of path: local-metre coordinates and how it is driven."""

    @property
    def coords(self) -> Any: ...  # (N, 2) array-like, local metres
    @property
    def kind(self) -> Kind: ...
    @property
    def direction(self) -> Direction: ...
    @property
    def cutting(self) -> bool: ...


def write_plan(
    segments: Iterable[SegmentLike],
    *,
    transform: Transform | None = None,
    stats: Mapping[str, Any] | None = None,
    leaving: Iterable[int] = (),
    cleanup_from: int | None = None,
    cleanup_seqs: Iterable[int] = (),
    **members: Any,
) -> PlanCollection:
    """The plan of ``segments`` in driving order, ``seq`` = their index.

    ``transform`` maps a list of local coordinates to output coordinates (``LocalFrame.coords_to_wgs84``);
    without it they stay in local metres. ``leaving``: the indices of the transits that may leave the
    field; from ``cleanup_from`` on, the segments are the cleanup stage's, and so are ``cleanup_seqs`` (the
    detours into corners, driven the same way). ``members`` are added to the
    collection (``field``, ``origin``, ``start``)."""
    leaves = set(leaving)
    cleanups = set(cleanup_seqs)
    features = []
    for seq, seg in enumerate(segments):
        coords = seg.coords.tolist() if hasattr(seg.coords, "tolist") else [list(c) for c in seg.coords]
        if transform is not None:
            coords = [list(map(float, c)) for c in transform(coords)]
        features.append(
            plan_feature(
                seq,
                seg.kind,
                seg.direction,
                seg.cutting,
                coords,
                leaves_field=seq in leaves,
                cleanup=(cleanup_from is not None and seq >= cleanup_from) or seq in cleanups,
            )
        )
    return collection(features, stats, **members)


def collection(
    features: list[PlanFeature], stats: Mapping[str, Any] | None = None, **members: Any
) -> PlanCollection:
    """A FeatureCollection of ``features`` (written by :func:`plan_feature`), ``stats`` and ``members``."""
    out: dict[str, Any] = {"type": "FeatureCollection", "features": features}
    if stats is not None:
        out["stats"] = dict(stats)
    out.update(members)
    return out  # type: ignore[return-value]


def reprojected(plan: Mapping[str, Any], transform: Transform) -> PlanCollection:
    """The same plan with every feature's coordinates mapped by ``transform`` (the rest unchanged)."""
    features = []
    for f in plan.get("features", []):
        coords = [list(c) for c in transform(f["geometry"]["coordinates"])]
        features.append({**f, "geometry": {**f["geometry"], "coordinates": coords}})
    return {**plan, "features": features}  # type: ignore[typeddict-item]
