"""The ingest's fast telemetry decoder holds to the wire contract: it accepts exactly what the pydantic
model accepts, with the same values, and refuses the rest with the same message."""

from __future__ import annotations

import json

import msgspec
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.fleet.ingest import WirePower, WireTelemetry, decode_telemetry, encode_telemetry
from protocol import messages as m

FUZZ = settings(max_examples=300, deadline=None)
VALID = m.Telemetry(
    mower_id="m1",
    boot="b",
    seq=3,
    t=1.0,
    lon=8.54,
    lat=47.37,
    x=1.5,
    y=-2.0,
    mission_id=4,
    mission_state="running",
    segment=2,
    cutting=True,
    power=m.Power(battery_pct=55.0),
)
# each bound of the model just inside and just outside, and values a lax parser might coerce
EDGES = [-1, 0, 1, 9, 10, 100, 101, 180, 181, -180, -181, 90, -90, 91, -91, 2**31 - 1, 2**31, 2**64]
EDGES += [1.0000001, 100.0000001, 180.0000001, -90.0000001, 1e308, -1e308, 0.5, 1.0, 0.0, -0.0]
EDGES += ["", "b", "b" * 64, "b" * 65, "running", "bogus", "1", "1.5", "true", True, False, None, [], {}]
json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.integers(min_value=-(2**40), max_value=2**40).map(str)
    | st.floats()
    | st.sampled_from(EDGES)
    | st.text(max_size=70),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=10), inner, max_size=3),
    max_leaves=10,
)


def _same_outcome(payload: bytes) -> None:
    try:
        want = m.decode(m.Telemetry, payload, m.MAX_TELEMETRY_BYTES)
    except m.ProtocolError as exc:
        try:
            got = decode_telemetry(payload)
        except m.ProtocolError as fast:
            assert str(fast) == str(exc)
            return
        raise AssertionError(f"the fast decoder accepted what the model refuses ({exc}): {got}") from None
    got = decode_telemetry(payload)
    assert msgspec.to_builtins(got) == want.model_dump(mode="json")
    assert json.loads(encode_telemetry(got)) == json.loads(want.model_dump_json())


def test_the_fast_decoder_has_every_field_of_the_model():
    assert set(WireTelemetry.__struct_fields__) == set(m.Telemetry.model_fields)
    assert set(WirePower.__struct_fields__) == set(m.Power.model_fields)


def test_what_an_agent_sends_decodes_to_the_same_message():
    _same_outcome(m.encode(VALID))
    _same_outcome(m.encode(m.Telemetry(mower_id="m1", boot="b", seq=0, t=0.0, lon=0.0, lat=0.0)))


def test_every_field_at_every_edge_gets_the_same_answer():
    raw = json.loads(m.encode(VALID))
    for key in raw:
        for value in EDGES:
            _same_outcome(json.dumps({**raw, key: value}).encode())
    for key in raw["power"]:
        for value in EDGES:
            _same_outcome(json.dumps({**raw, "power": {**raw["power"], key: value}}).encode())


@FUZZ
@given(data=st.data())
def test_valid_telemetry_with_fields_damaged_gets_the_same_answer(data):
    raw = json.loads(m.encode(VALID))
    for _ in range(data.draw(st.integers(1, 3))):
        key = data.draw(st.sampled_from(sorted(raw)))
        if key == "power" and data.draw(st.booleans()):
            raw["power"][data.draw(st.sampled_from(sorted(raw["power"])))] = data.draw(json_values)
        elif data.draw(st.integers(0, 5)) == 0:
            del raw[key]
        else:
            raw[key] = data.draw(json_values)
    _same_outcome(json.dumps(raw).encode())


@FUZZ
@given(raw=st.binary(max_size=200) | json_values.map(lambda v: json.dumps(v).encode()))
def test_any_payload_gets_the_same_answer(raw):
    _same_outcome(raw)


def test_oversized_and_non_finite_payloads_are_refused_alike():
    for payload in (
        b"x" * (m.MAX_TELEMETRY_BYTES + 1),
        m.encode(VALID).replace(b'"t":1.0', b'"t":1e999'),
        m.encode(VALID).replace(b'"t":1.0', b'"t":NaN'),
        m.encode(VALID).replace(b'"x":1.5', b'"x":-Infinity'),
        b"[" * 5000,
    ):
        _same_outcome(payload)
