"""The hot path of telemetry ingest: wire telemetry decoded and checked by msgspec, in C.

`decode_telemetry` accepts exactly what `protocol.messages.decode(Telemetry, ...)` accepts, with the same
values, and refuses the rest with the same ProtocolError. A well-formed sample (every sample a real agent
sends) is decoded and checked in one pass by msgspec into a `WireTelemetry`, about a tenth of the cost of
the pydantic model, and re-encoded for the live clients just as cheaply. Anything msgspec refuses takes
the slow path through the pydantic model, which says what is wrong, or accepts what only its lax
coercion takes (a number in a string, say); so the wire contract stays the pydantic model's.

The decoded structs hold only numbers, strings and a struct of numbers, so they can never be part of a
reference cycle: they are kept out of the garbage collector's sight (``gc=False``), which spares every
sample the collector's bookkeeping and a full collection the walk over the fleet's newest samples.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from protocol.messages import (
    INT32_MAX,
    MAX_TELEMETRY_BYTES,
    MissionState,
    ProtocolError,
    Telemetry,
    decode,
)

_BIG = 1.7976931348623157e308  # the largest finite float: bounds that refuse infinity (and NaN)
Finite = Annotated[float, msgspec.Meta(ge=-_BIG, le=_BIG)]
Share = Annotated[float, msgspec.Meta(ge=0, le=100)]
Int32 = Annotated[int, msgspec.Meta(ge=0, le=INT32_MAX)]


class WirePower(msgspec.Struct, gc=False):
    engine_on: bool = False
    engine_rpm: Finite = 0.0
    fuel_pct: Share = 100.0
    generator_on: bool = False
    battery_pct: Share = 100.0
    battery_v: Finite = 0.0


class WireTelemetry(msgspec.Struct, gc=False):
    """protocol.messages.Telemetry, field for field and bound for bound (tests hold the two together)."""

    v: Literal[1]
    mower_id: str
    boot: Annotated[str, msgspec.Meta(min_length=1, max_length=64)]
    seq: Int32
    t: Finite
    lon: Annotated[float, msgspec.Meta(ge=-180, le=180)]
    lat: Annotated[float, msgspec.Meta(ge=-90, le=90)]
    x: Finite | None = None
    y: Finite | None = None
    heading_deg: Finite = 0.0
    speed_mps: Finite = 0.0
    steering_deg: Finite = 0.0
    fix_quality: Annotated[int, msgspec.Meta(ge=0, le=9)] = 0
    deck_height_cm: Finite = 8.0
    blade_on: bool = False
    cutting: bool = False
    power: WirePower = msgspec.field(default_factory=WirePower)
    mission_id: Int32 | None = None
    mission_state: MissionState | None = None
    progress: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.0
    segment: Int32 | None = None
    cross_track_m: Finite | None = None
    cut_width_m: Finite | None = None
    safety: str | None = None
    replayed: bool = False
    radar: str | None = None


_decoder = msgspec.json.Decoder(WireTelemetry)
_encoder = msgspec.json.Encoder()
encode_telemetry = _encoder.encode  # WireTelemetry -> JSON bytes, every field, as the model writes them
# The fast path alone, for a loop over a batch (no call of ours per sample): a payload of at most
# MAX_TELEMETRY_BYTES that it refuses with FAST_DECODE_ERRORS goes to decode_telemetry_slow.
decode_wire = _decoder.decode
FAST_DECODE_ERRORS = (msgspec.DecodeError, UnicodeEncodeError)


def decode_telemetry(payload: bytes) -> WireTelemetry:
    """A wire telemetry sample, or ProtocolError (the pydantic model's) that says what is wrong."""
    if len(payload) <= MAX_TELEMETRY_BYTES:
        try:
            return _decoder.decode(payload)
        except FAST_DECODE_ERRORS:
            pass
    return decode_telemetry_slow(payload)


def decode_telemetry_slow(payload: bytes) -> WireTelemetry:
    """decode_telemetry through the pydantic model only: what the fast path refused, or a payload too
    large for it."""
    model = decode(Telemetry, payload, MAX_TELEMETRY_BYTES)  # raises what is wrong
    try:
        return msgspec.convert(model.model_dump(), WireTelemetry)
    except msgspec.ValidationError as exc:
        raise ProtocolError(f"Telemetry: {exc}") from exc
