"""The Continental ARS 408-21 object list on CAN, decoded with cantools from ``ars408.dbc``.

Every measurement cycle (about 70 ms) a sensor sends ``Obj_0_Status`` (0x60A: how many objects follow and
a cycle counter) and then one ``Obj_1_General`` (0x60B) per object: its position relative to the sensor
(``Obj_DistLong`` forward, ``Obj_DistLat`` to the left, metres), relative velocity, dynamic property and
radar cross section. A sensor configured with ID ``n`` sends each message at its ID + ``0x10 * n``, so
several radars (one looking forward, one back) share a bus.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import cantools
from cantools.database.can import Database

STATUS_ID = 0x60A
GENERAL_ID = 0x60B
SENSOR_ID_STEP = 0x10


@cache
def database() -> Database:
    db = cantools.database.load_file(Path(__file__).with_name("ars408.dbc"))
    assert isinstance(db, Database)
    return db


def frame_ids(sensor_id: int) -> tuple[int, int]:
    """``(Obj_0_Status, Obj_1_General)`` arbitration IDs of the sensor with this ID (0 to 7)."""
    if not 0 <= sensor_id <= 7:
        raise ValueError(f"ARS408 sensor ID must be 0 to 7, got {sensor_id}")
    step = SENSOR_ID_STEP * sensor_id
    return STATUS_ID + step, GENERAL_ID + step


@dataclass(frozen=True)
class Detection:
    """One object of a cycle, in the sensor's frame (x forward, y left, metres; velocities m/s)."""

    obj_id: int
    dist_long_m: float
    dist_lat_m: float
    vrel_long_mps: float = 0.0
    vrel_lat_mps: float = 0.0
    dyn_prop: int = 1  # stationary
    rcs_dbm2: float = 0.0


def encode_status(n_objects: int, counter: int) -> bytes:
    msg = database().get_message_by_frame_id(STATUS_ID)
    return bytes(
        msg.encode(
            {"Obj_NofObjects": n_objects, "Obj_MeasCounter": counter % 65536, "Obj_InterfaceVersion": 0}
        )
    )


def encode_general(d: Detection) -> bytes:
    msg = database().get_message_by_frame_id(GENERAL_ID)
    return bytes(
        msg.encode(
            {
                "Obj_ID": d.obj_id,
                "Obj_DistLong": d.dist_long_m,
                "Obj_DistLat": d.dist_lat_m,
                "Obj_VrelLong": d.vrel_long_mps,
                "Obj_VrelLat": d.vrel_lat_mps,
                "Obj_DynProp": d.dyn_prop,
                "Obj_RCS": d.rcs_dbm2,
            }
        )
    )


def _signals(frame_id: int, data: bytes) -> dict[str, float]:
    """The message's signals by name, as numbers (choices are not decoded to their names)."""
    decoded = database().get_message_by_frame_id(frame_id).decode(data, decode_choices=False)
    if not isinstance(decoded, Mapping):
        raise ValueError(f"ARS408 frame {frame_id:#x} did not decode to signals")
    signals: dict[str, float] = {}
    for name, value in decoded.items():
        if not isinstance(value, int | float):
            raise ValueError(f"ARS408 frame {frame_id:#x}: signal {name} is not a number: {value!r}")
        signals[name] = value
    return signals


def decode_status(data: bytes) -> tuple[int, int]:
    """``(number of objects that follow, cycle counter)``."""
    v = _signals(STATUS_ID, data)
    return int(v["Obj_NofObjects"]), int(v["Obj_MeasCounter"])


def decode_general(data: bytes) -> Detection:
    v = _signals(GENERAL_ID, data)
    return Detection(
        obj_id=int(v["Obj_ID"]),
        dist_long_m=float(v["Obj_DistLong"]),
        dist_lat_m=float(v["Obj_DistLat"]),
        vrel_long_mps=float(v["Obj_VrelLong"]),
        vrel_lat_mps=float(v["Obj_VrelLat"]),
        dyn_prop=int(v["Obj_DynProp"]),
        rcs_dbm2=float(v["Obj_RCS"]),
    )
