"""Plain types of the coverage planner: parameters, segments, plans and the planning error."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from backend.planning.clothoid import DEFAULT_SHARPNESS
from protocol.plan_format import Direction, Kind, PlanCollection, Transform, write_plan

Pattern = Literal["auto", "round_trip", "boustrophedon"]

PATTERNS = ("auto", "round_trip", "boustrophedon")


class PlanningError(ValueError):
    """The field or the vehicle makes a plan impossible; the message says why, in words a user understands."""


# The numeric parameters of :class:`PlanParams`: (name in messages, attribute, unit, whether zero is
# allowed), in the order their ranges are checked. Whether each is finite is checked first, in the same
# order but with the shift sharpness last.
_NUMBERS: tuple[tuple[str, str, str, bool], ...] = (
    ("cut width", "cut_width_m", "m", False),
    ("minimum turning radius", "min_turn_radius_m", "m", True),
    ("speed", "speed_mps", "m/s", False),
    ("reverse speed", "reverse_speed_mps", "m/s", False),
    ("turn speed", "turn_speed_mps", "m/s", False),
    ("shift sharpness", "shift_sharpness", "1/m2", False),
    ("cusp time", "cusp_time_s", "s", True),
    ("reference offset", "reference_offset_m", "m", True),
    ("reverse lead", "reverse_lead_m", "m", True),
)


@dataclass(frozen=True)
class PlanParams:
    """Vehicle and pattern parameters.

    ``angle_deg`` is the swath direction as a compass bearing in the field's local frame: degrees clockwise
    from +y (north), so 0 means swaths run north-south and 90 east-west. It is the angle gamma of the
    paper's eq. (4) (the y' axis is the swath direction). ``None`` lets the planner search for the best one.
    ``headland_passes=None`` picks the number of passes the chosen line-change manoeuvre needs.

    For the tracker: ``reference_offset_m`` is how far the planned point (the cutter) lies ahead of the
    rear axle. A body point d ahead of a rear axle turning on radius R turns on sqrt(R^2 + d^2), so every
    curve is planned on that radius and the rear axle never has to turn tighter than R.
    ``reverse_lead_m`` is the straight the mower backs up along the line before each reverse S-shift of
    the round trip, to settle onto the line in reverse after the cusp: the cutter trails the rear axle
    in reverse, and a shift that starts right at the cusp asks the rear axle to be on its way already.
    ``shift_sharpness`` (1/m2) is how fast the S-shifts' curvature may change per metre: clothoids of
    it lead into and out of their arcs (:mod:`.clothoid`); the default suits the default vehicle at the
    follower's settle speed (:func:`.clothoid.sharpness_for`); ``None`` joins straights and arcs directly.
    ``footprint`` is the vehicle's body outline (corners in the vehicle frame: x forward from the rear
    axle, y left, metres): the plan keeps all of it in the field (:mod:`.footprint`); without it, the deck.
    ``per_cell_angles`` lets large cells of a non-convex field (an L's arms) have their own swath angle
    when that plans better.
    """

    cut_width_m: float
    min_turn_radius_m: float
    pattern: Pattern = "auto"
    headland_passes: int | None = None
    angle_deg: float | None = None
    speed_mps: float = 1.5
    reverse_speed_mps: float = 1.5
    turn_speed_mps: float = 1.0
    cusp_time_s: float = 2.0
    reference_offset_m: float = 0.8
    reverse_lead_m: float = 0.6
    shift_sharpness: float | None = DEFAULT_SHARPNESS
    per_cell_angles: bool = True
    footprint: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        self._check_numbers()
        self._check_choices()

    def _check_numbers(self) -> None:
        """Every number is finite (all checked before any range), then within its range (:data:`_NUMBERS`)."""
        values = {name: self._number(attr) for name, attr, _, _ in _NUMBERS}
        for name, _, _, _ in sorted(_NUMBERS, key=lambda row: row[0] == "shift sharpness"):
            value = values[name]
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise PlanningError(f"{name} must be a finite number, got {value!r}")
        for name, _, unit, zero_ok in _NUMBERS:
            value = values[name]
            if value < 0 or (value == 0 and not zero_ok):
                limit = "not be negative" if zero_ok else "be positive"
                raise PlanningError(f"{name} must {limit}, got {value} {unit}")

    def _number(self, attr: str) -> Any:
        """The parameter ``attr`` as it is range-checked: no shift sharpness (``None``) passes as 1."""
        value = getattr(self, attr)
        return 1.0 if attr == "shift_sharpness" and value is None else value

    def _check_choices(self) -> None:
        """The footprint, the pattern, the number of headland passes and the angle."""
        if self.footprint is not None:
            pts = np.asarray(self.footprint, dtype=float)
            if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.isfinite(pts).all():
                raise PlanningError("footprint must be at least 3 finite (x, y) corners in metres")
        if self.pattern not in PATTERNS:
            raise PlanningError(f"pattern must be one of {', '.join(PATTERNS)}, got {self.pattern!r}")
        if self.headland_passes is not None and (
            isinstance(self.headland_passes, bool)
            or not isinstance(self.headland_passes, int)
            or self.headland_passes < 0
        ):
            raise PlanningError(
                f"headland passes must be a non-negative integer, got {self.headland_passes!r}"
            )
        if self.angle_deg is not None and (
            not isinstance(self.angle_deg, int | float) or not math.isfinite(self.angle_deg)
        ):
            raise PlanningError(f"angle must be a finite number of degrees, got {self.angle_deg!r}")

    @property
    def turn_radius(self) -> float:
        """Radius used for every planned curve: at least R at the rear axle, sqrt(R^2 + d^2) at the
        planned point d ahead of it, and never zero (a pivot is not a curve)."""
        return math.hypot(max(self.min_turn_radius_m, 1e-3), self.reference_offset_m)


@dataclass
class Segment:
    """One piece of the path driven without changing kind, direction or cutter state."""

    coords: np.ndarray
    kind: Kind
    direction: Direction = "forward"
    cutting: bool = True

    def __post_init__(self) -> None:
        self.coords = np.asarray(self.coords, dtype=float).reshape(-1, 2)

    @property
    def length(self) -> float:
        if len(self.coords) < 2:
            return 0.0
        return float(np.hypot(*np.diff(self.coords, axis=0).T).sum())


@dataclass
class Plan:
    """An ordered, drivable coverage path and its figures."""

    segments: list[Segment]
    stats: dict[str, Any] = field(default_factory=dict)
    #: indices of transits between separate parts of a multi-part field (they must leave the field)
    exempt: list[int] = field(default_factory=list)
    #: what of the planned region the cutting segments leave uncut, as the planner's own sweep found it
    #: (kept so that the figures of the finished plan need not sweep the whole path again)
    uncut: Any = field(default=None, repr=False, compare=False)

    def to_feature_collection(self, transform: Transform | None = None) -> PlanCollection:
        """GeoJSON FeatureCollection in driving order (:mod:`protocol.plan_format`).

        ``transform`` maps an (N, 2) list of local coordinates to output coordinates, for example
        ``LocalFrame.coords_to_wgs84``; without it the coordinates stay in local metres.
        """
        return write_plan(
            self.segments,
            transform=transform,
            stats=stats_in(self.stats, transform),
            leaving=self.exempt,  # hops between parts of a multi-part field: the mower may leave it there
            cleanup_from=self.stats.get("cleanup_from_seq"),  # the cleanup stage's passes and ways to them
            cleanup_seqs=self.stats.get("corner_detour_seqs") or (),  # detours into corners, driven alike
        )


def stats_in(stats: dict[str, Any], transform: Transform | None) -> dict[str, Any]:
    """``stats`` with the points they name (``unmowed_regions[].at``) in the frame ``transform`` maps to."""
    out = dict(stats)
    regions = out.get("unmowed_regions")
    if transform is not None and regions:
        moved = transform([r["at"] for r in regions])
        out["unmowed_regions"] = [
            {**r, "at": [float(c) for c in at]} for r, at in zip(regions, moved, strict=True)
        ]
    return out
