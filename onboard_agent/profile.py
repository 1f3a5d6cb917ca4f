"""The agent's configuration file: the mower's vehicle profile (TOML or JSON).

    # mower.toml
    [vehicle]
    name = "north-1"
    cut_width_m = 1.2
    cutter_offset_m = 0.8
    wheelbase_m = 1.6
    track_m = 1.3
    max_steer_deg = 30
    max_speed_mps = 1.5
    max_reverse_speed_mps = 1.0
    deck_height_cm = [8, 30]

    [vehicle.footprint]     # body outline, wheels and deck included: x forward from the rear axle, y left
    type = "Polygon"
    coordinates = [[[-0.35, -0.8], [2.0, -0.8], [2.0, 0.8], [-0.35, 0.8], [-0.35, -0.8]]]

A file whose profile is inconsistent (a turning radius tighter than the steering allows, an outline that
leaves out a wheel or the deck) is refused with one line that says what is wrong.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from protocol.vehicle import VehicleProfile


class ProfileError(ValueError):
    """The configuration file cannot be read or its profile is inconsistent."""


def vehicle_from(data: dict[str, Any], where: str) -> VehicleProfile:
    try:
        return VehicleProfile.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first.get("loc", ()))
        msg = str(first.get("msg", "")).removeprefix("Value error, ")
        raise ProfileError(f"{where}: vehicle{'.' + loc if loc else ''}: {msg}") from None


def load_vehicle(path: Path, overrides: dict[str, Any] | None = None) -> VehicleProfile:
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
