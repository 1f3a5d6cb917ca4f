"""The one description of a mower: deck, steering geometry, body outline, speeds and deck heights.

The agent reads it from its configuration file and announces it in its status; the backend stores it,
plans for it and checks plans against it; the onboard trackers, the kinematics (seed paper, eqs. (1)-(3))
and the simulator take their constants from it.

Vehicle frame: metres, ``x`` forward from the centre of the rear axle, ``y`` to the left. The body
outline (``footprint``) is a GeoJSON Polygon in that frame, wheels, deck and overhangs included.

The minimum turning radius of the rear-axle centre follows from the steering geometry: the equivalent
bicycle's steering angle ``delta`` turns the rear axle on ``R = L / tan(delta)`` (eq. (1) with the
virtual front wheel on the centreline), so a profile may state a wider radius than ``L / tan(delta_max)``
(a software limit), never a tighter one.
"""

from __future__ import annotations

import itertools
import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import shapely
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from shapely.geometry import LineString, Polygon

#: how much tighter than the steering geometry a stated radius may be (rounding of 2.771 m to 2.77 m)
RADIUS_SLACK_M = 0.01
#: how far a deck's cutting width may differ from a plan's and still drive it
WIDTH_TOLERANCE_M = 0.05


#: a coordinate of a body outline: a mower is no more than 50 m from its rear axle
Metres = Annotated[float, Field(ge=-50, le=50)]


class Footprint(BaseModel):
    """A GeoJSON Polygon in the vehicle frame (one ring; metres)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    type: Literal["Polygon"] = "Polygon"
    coordinates: list[Annotated[list[tuple[Metres, Metres]], Field(max_length=256)]] = Field(
        min_length=1, max_length=1
    )

    def polygon(self) -> Polygon:
        return Polygon(self.coordinates[0])


def box(x_min: float, x_max: float, half_width: float) -> Footprint:
    """A rectangular outline from ``x_min`` to ``x_max`` along the body, ``half_width`` to each side."""
    ring = [(x_min, -half_width), (x_max, -half_width), (x_max, half_width), (x_min, half_width)]
    return Footprint(coordinates=[[*ring, ring[0]]])


class VehicleProfile(BaseModel):
    """A mower as the planner, the agent and the simulator see it (the seed paper's
    simulated mower with a 1.2 m deck, 0.8 m ahead of the rear axle)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    name: str = Field(default="default", max_length=200)
    cut_width_m: float = Field(default=1.2, gt=0.05, le=20)
    cutter_offset_m: float = Field(default=0.8, ge=0, le=10)  # deck centre ahead of the rear axle
    wheelbase_m: float = Field(default=1.6, gt=0, le=10)
    track_m: float = Field(default=1.3, gt=0, le=10)
    max_steer_deg: float = Field(default=30.0, ge=1, le=80)
    #: None: the steering geometry's own, L / tan(max_steer)
    min_turn_radius_m: float = Field(default=None, ge=0, le=100, validate_default=False)  # type: ignore[assignment]
    #: None: a box round the wheels and the deck, 0.35 m behind the rear axle to 0.4 m ahead of the front
    footprint: Footprint = Field(default=None, validate_default=False)  # type: ignore[assignment]
    max_speed_mps: float = Field(default=1.5, gt=0, le=5)
    max_reverse_speed_mps: float = Field(default=1.0, gt=0, le=5)
    deck_height_cm: tuple[float, float] = (8.0, 30.0)
    steer_tau_s: float = Field(default=0.15, gt=0, le=5)  # first-order steering lag
    steer_rate_deg_s: float = Field(default=40.0, gt=0, le=360)

    @model_validator(mode="before")
    @classmethod
    def _derived_defaults(cls, data: Any) -> Any:
        """The radius from the steering geometry, the outline from the wheels and the deck."""
        if not isinstance(data, dict):
            return data
        data = dict(data)
        try:
            wheelbase = float(data.get("wheelbase_m", 1.6))
            if data.get("min_turn_radius_m") is None:
                steer = math.radians(float(data.get("max_steer_deg", 30.0)))
                data["min_turn_radius_m"] = wheelbase / math.tan(steer)
            if data.get("footprint") is None:
                half = max(
                    float(data.get("track_m", 1.3)) / 2 + 0.15, float(data.get("cut_width_m", 1.2)) / 2
                )
                front = max(wheelbase + 0.4, float(data.get("cutter_offset_m", 0.8)) + 0.4)
                data["footprint"] = box(-0.35, front, half)
        except (TypeError, ValueError, ArithmeticError):
            pass  # the field validators say what is wrong
        return data

    @model_validator(mode="after")
    def _consistent(self) -> VehicleProfile:
        steering = self.steering_radius_m
        if self.min_turn_radius_m + RADIUS_SLACK_M < steering:
            raise ValueError(
                f"min_turn_radius_m {self.min_turn_radius_m:g} m is tighter than the steering allows: a "
                f"{self.wheelbase_m:g} m wheelbase at {self.max_steer_deg:g} deg turns on at least "
                f"{steering:.2f} m"
            )
        lo, hi = self.deck_height_cm
        if not 0 < lo <= hi <= 100:
            raise ValueError(
                f"deck_height_cm must be [min, max] with 0 < min <= max <= 100, got [{lo}, {hi}]"
            )
        ring = self.footprint.coordinates[0]
        if len(ring) < 4 or ring[0] != ring[-1]:
            raise ValueError("footprint: a closed ring of at least 3 corners (first point repeated last)")
        body = self.footprint.polygon()
        if not body.is_valid or body.area <= 0:
            raise ValueError("footprint: the outline crosses itself or has no area")
        half = self.track_m / 2
        wheels = [(0.0, half), (0.0, -half), (self.wheelbase_m, half), (self.wheelbase_m, -half)]
        outside = [w for w in wheels if not body.buffer(1e-9).contains(shapely.Point(w))]
        if outside:
            raise ValueError(
                f"footprint does not contain the wheel at {outside[0]} (wheelbase {self.wheelbase_m:g} m, "
                f"track {self.track_m:g} m): the outline must include the wheels"
            )
        deck = LineString(
            [(self.cutter_offset_m, -self.cut_width_m / 2), (self.cutter_offset_m, self.cut_width_m / 2)]
        )
        if not body.buffer(1e-9).contains(deck):
            raise ValueError(
                f"footprint does not contain the {self.cut_width_m:g} m deck at {self.cutter_offset_m:g} m "
                "ahead of the rear axle: the outline must include the deck"
            )
        return self

    # -- derived figures ---------------------------------------------------------------------------------
    @property
    def steering_radius_m(self) -> float:
        """The tightest rear-axle radius the steering allows, L / tan(delta_max)."""
        return self.wheelbase_m / math.tan(math.radians(self.max_steer_deg))

    @property
    def max_steer_rad(self) -> float:
        return math.radians(self.max_steer_deg)

    @property
    def cutter_turn_radius_m(self) -> float:
        """Radius the cutter centre turns on when the rear axle turns on the minimum radius."""
        return math.hypot(self.min_turn_radius_m, self.cutter_offset_m)

    def body(self) -> Polygon:
        return self.footprint.polygon()

    def outline(self) -> np.ndarray:
        """The outline's corners (K, 2), without the repeated closing point."""
        return np.asarray(self.footprint.coordinates[0][:-1], dtype=float)

    def api(self) -> dict[str, Any]:
        """The profile as ``GET /mowers/{id}`` shows it (CONTRACT ``vehicle``)."""
        return self.model_dump(mode="json")

    # -- can this vehicle drive a plan made for another? -------------------------------------------------
    def refusals(
        self,
        cut_width_m: float,
        planned_turn_radius_m: float | None,
    ) -> list[str]:
        """Why this vehicle cannot drive a plan made for a cut of ``cut_width_m`` whose curves (at the
        cutter) are no tighter than ``planned_turn_radius_m``; empty if it can. Whether its body fits
        the field along the plan is the footprint sweep's question."""
        out = []
        if abs(cut_width_m - self.cut_width_m) > WIDTH_TOLERANCE_M:
            out.append(f"plan is for a {cut_width_m:g} m cut; this mower's deck cuts {self.cut_width_m:g} m")
        need = self.cutter_turn_radius_m
        if planned_turn_radius_m is not None and planned_turn_radius_m + RADIUS_SLACK_M < need:
            out.append(
                f"plan curves on a {planned_turn_radius_m:.2f} m radius at the cutter; this mower turns on "
                f"at least {self.min_turn_radius_m:.2f} m with its cutter {self.cutter_offset_m:g} m ahead "
                f"of the rear axle, so its cutter needs {need:.2f} m"
            )
        return out

    def same_body(self, footprint: Footprint | None) -> bool:
        if footprint is None:
            return False
        mine, theirs = self.body(), footprint.polygon()
        return bool(mine.equals_exact(theirs, 1e-6) or theirs.buffer(1e-6).contains(mine))


DEFAULT_PROFILE = VehicleProfile()


# -- the profile file (``mower-agent run --config``, ``mowfleet plan --vehicle``) ----------------------------
# The profile file: the mower's vehicle profile as the ``vehicle`` table of a TOML or JSON file.
#
#     # mower.toml
#     [vehicle]
#     name = "north-1"
#     cut_width_m = 1.2
#     cutter_offset_m = 0.8
#     wheelbase_m = 1.6
#     track_m = 1.3
#     max_steer_deg = 30
#     max_speed_mps = 1.5
#     max_reverse_speed_mps = 1.0
#     deck_height_cm = [8, 30]
#
#     [vehicle.footprint]     # body outline, wheels and deck included: x forward from the rear axle, y left
#     type = "Polygon"
#     coordinates = [[[-0.35, -0.8], [2.0, -0.8], [2.0, 0.8], [-0.35, 0.8], [-0.35, -0.8]]]
#
# A file whose profile is inconsistent (a turning radius tighter than the steering allows, an outline that
# leaves out a wheel or the deck) is refused with one line that says what is wrong.


class ProfileError(ValueError):
    """The profile file cannot be read or its profile is inconsistent."""


def vehicle_from(data: dict[str, Any], where: str) -> VehicleProfile:
    try:
        return VehicleProfile.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first.get("loc", ()))
        msg = str(first.get("msg", "")).removeprefix("Value error, ")
        raise ProfileError(f"{where}: vehicle{'.' + loc if loc else ''}: {msg}") from None


def load_vehicle(path: Path | None, overrides: dict[str, Any] | None = None) -> VehicleProfile:
    """The ``vehicle`` table of a TOML or JSON file (the default profile without a file), with
    ``overrides`` (command-line options) applied before it is checked."""
    data: dict[str, Any] = {}
    if path is not None:
        try:
            text = Path(path).read_text()
            doc = json.loads(text) if str(path).endswith(".json") else tomllib.loads(text)
        except OSError as exc:
            raise ProfileError(f"{path}: cannot read: {exc.strerror}") from None
        except (ValueError, tomllib.TOMLDecodeError) as exc:
            raise ProfileError(
                f"{path}: not valid {'JSON' if str(path).endswith('.json') else 'TOML'}: {exc}"
            ) from None
        if not isinstance(doc, dict) or not isinstance(doc.get("vehicle"), dict):
            raise ProfileError(f"{path}: expected a 'vehicle' table with the mower's profile")
        data = dict(doc["vehicle"])
    data.update(overrides or {})
    return vehicle_from(data, str(path) if path is not None else "profile")


def tractrix(cutter: np.ndarray, d: float, body0: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The rear axle dragged by the cutter centre at ``d`` along the polyline ``cutter``, from body
    heading ``body0`` (a unit vector): rear-axle points and the cutter stations they belong to.

    The rear axle moves along the body axis, ``r = c - d b``, ``r' || b``. On each straight edge (unit
    ``u``) the angle ``phi`` from ``u`` to the body obeys ``phi' = -sin(phi) / d``, so ``tan(phi / 2)``
    decays as ``exp(-s / d)``: the edge is integrated in closed form, sampled every ``step`` while the
    body still turns, and every edge end is kept. An edge no longer than ``step`` (a curve's) has its
    end alone; a long one's samples are computed at once.
    """
    rx, ry = float(cutter[0][0] - d * body0[0]), float(cutter[0][1] - d * body0[1])
    xs, ys, stations = [rx], [ry], [0.0]
    s0 = 0.0
    atan, exp, cos, sin = math.atan, math.exp, math.cos, math.sin
    pts = cutter.tolist()
    for (ax, ay), (bx, by) in itertools.pairwise(pts):
        length = math.hypot(bx - ax, by - ay)
        if length <= 0:
            continue
        ux, uy = (bx - ax) / length, (by - ay) / length
        vx, vy = ax - rx, ay - ry
        phi0 = math.atan2(ux * vy - uy * vx, ux * vx + uy * vy)
        t0 = math.tan(phi0 / 2.0) if abs(phi0) < math.pi - 1e-9 else math.copysign(1e9, phi0)
        settle = d * math.log(max(abs(t0), 1e-12) / 1e-9) if abs(t0) > 1e-9 else 0.0
        n = math.ceil(min(length, settle) / step)
        if n == 0 or length <= step:  # the edge's end alone
            phi = 2.0 * atan(t0 * exp(-length / d))
            c, sn = cos(phi), sin(phi)
            rx, ry = ax + length * ux - d * (c * ux - sn * uy), ay + length * uy - d * (sn * ux + c * uy)
            xs.append(rx)
            ys.append(ry)
            stations.append(s0 + length)
        else:
            s = np.arange(1, n + 1) * step
            s = np.append(s[s < length], length)
            phi_s = 2.0 * np.arctan(t0 * np.exp(-s / d))
            c_s, sn_s = np.cos(phi_s), np.sin(phi_s)
            xs.extend((ax + s * ux - d * (c_s * ux - sn_s * uy)).tolist())
            ys.extend((ay + s * uy - d * (sn_s * ux + c_s * uy)).tolist())
            stations.extend((s0 + s).tolist())
            rx, ry = xs[-1], ys[-1]
        s0 += length
    return np.column_stack([xs, ys]), np.asarray(stations)
