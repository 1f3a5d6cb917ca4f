"""Hypothesis fuzzing of the wire decoder: any payload is a valid message or a ProtocolError.

Both ends decode everything they receive with `protocol.messages.decode`; nothing else may escape from
it (a crash in a subscriber callback would drop the sample silently or stall the link), and what it
accepts holds only finite numbers and re-encodes to the same message.
"""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import messages as m

MODELS = [m.Telemetry, m.Event, m.MissionOrder, m.Reply, m.Command, m.Status, m.ReplayRequest, m.Heartbeat]
LIMIT = 64 * 1024
FUZZ = settings(max_examples=80, deadline=None)

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=10),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=10), inner, max_size=4),
    max_leaves=30,
)

VALID = {
    m.Telemetry: m.Telemetry(mower_id="m1", boot="b", seq=3, t=1.0, lon=8.54, lat=47.37),
    m.Event: m.Event(mower_id="m1", boot="b", seq=1, t=1.0, kind="alert", code="fix_lost"),
    m.MissionOrder: m.MissionOrder(
        mission_id=1,
        origin=(8.54, 47.37),
        field={"type": "Polygon", "coordinates": [[[0, 0], [10, 0], [10, 10], [0, 0]]]},
        plan={"type": "FeatureCollection", "features": []},
        cut_width_m=1.2,
        min_turn_radius_m=2.77,
        plan_hash="0" * 64,
    ),
    m.Reply: m.Reply(accepted=True),
    m.Command: m.Command(command="pause", command_id="c1"),
    m.Status: m.Status(mower_id="m1", boot="b", t=1.0),
    m.ReplayRequest: m.ReplayRequest(boot="b", first_seq=0, last_seq=10),
    m.Heartbeat: m.Heartbeat(t=1.0),
}


def _all_finite(value) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_all_finite(v) for v in value.values())
    if isinstance(value, list | tuple):
        return all(_all_finite(v) for v in value)
    return True


def _decode_or_refuse(model, payload: bytes) -> None:
    try:
        msg = m.decode(model, payload, LIMIT)
    except m.ProtocolError as exc:
        assert str(exc).startswith(model.__name__), "the error names the message it was decoding"
        return
    assert _all_finite(msg.model_dump())
    assert m.decode(model, m.encode(msg), LIMIT) == msg


@pytest.mark.parametrize("model", MODELS, ids=lambda c: c.__name__)
@FUZZ
@given(raw=st.binary(max_size=300))
def test_random_bytes_are_refused(model, raw):
    _decode_or_refuse(model, raw)


@pytest.mark.parametrize("model", MODELS, ids=lambda c: c.__name__)
@FUZZ
@given(data=st.data())
def test_valid_messages_with_one_field_damaged(model, data):
    """Each field of a valid message replaced by any JSON value, NaN and huge numbers included."""
    raw = json.loads(m.encode(VALID[model]))
    key = data.draw(st.sampled_from(sorted(raw)))
    raw[key] = data.draw(json_values)
    if data.draw(st.booleans()):
        raw[data.draw(st.text(max_size=8))] = data.draw(json_values)
    _decode_or_refuse(model, json.dumps(raw).encode())


@pytest.mark.parametrize("model", MODELS, ids=lambda c: c.__name__)
@FUZZ
@given(value=json_values)
def test_any_json_document_is_refused_or_valid(model, value):
    _decode_or_refuse(model, json.dumps(value).encode())


@pytest.mark.parametrize("model", MODELS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("payload", [b"[" * 5000, b'{"v": 1, "a": ' * 3000, b"[" * 100 + b"]" * 100])
def test_deeply_nested_json_is_refused(model, payload):
    with pytest.raises(m.ProtocolError):
        m.decode(model, payload, LIMIT)


@pytest.mark.parametrize("model", MODELS, ids=lambda c: c.__name__)
def test_oversized_payload_is_refused_before_parsing(model):
    with pytest.raises(m.ProtocolError, match="exceeds the limit"):
        m.decode(model, b"[" * (LIMIT + 1), LIMIT)


@pytest.mark.parametrize("bad", ["Infinity", "-Infinity", "NaN"])
def test_non_finite_numbers_deep_in_free_form_json_are_refused(bad):
    raw = json.loads(m.encode(VALID[m.MissionOrder]))
    raw["field"] = {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, float(bad)], [0, 0]]]}
    with pytest.raises(m.ProtocolError, match="not a finite number"):
        m.decode(m.MissionOrder, json.dumps(raw).encode(), m.MAX_MISSION_BYTES)
    reply = {"v": 1, "accepted": True, "data": {"": float(bad)}}
    with pytest.raises(m.ProtocolError, match="not a finite number"):
        m.decode(m.Reply, json.dumps(reply).encode(), LIMIT)
