"""CANopen framing: expedited SDO requests and answers, NMT, heartbeat, EMCY and PDO mapping entries."""

from __future__ import annotations

import struct

from hypothesis import given
from hypothesis import strategies as st

from onboard_agent.motors import canopen as co
from onboard_agent.motors import cia402 as ds


def _range(fmt: str) -> tuple[int, int]:
    bits = struct.calcsize(fmt) * 8
    return (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if fmt.islower() else (0, 2**bits - 1)


_FORMATS = {fmt: _range(fmt) for fmt in "BbHhIi"}


@st.composite
def var_and_value(draw):
    fmt = draw(st.sampled_from(sorted(_FORMATS)))
    low, high = _FORMATS[fmt]
    var = co.Var(draw(st.integers(0x1000, 0x9FFF)), draw(st.integers(0, 255)), fmt)
    return var, draw(st.integers(low, high))


@given(var_and_value(), st.integers(1, 127))
def test_sdo_download_request_carries_the_value_and_its_size(vv, node):
    var, value = vv
    msg = co.sdo_download(node, var, value)
    assert msg.arbitration_id == 0x600 + node and len(msg.data) == 8
    request = co.parse_sdo(msg.data, from_server=False)
    assert (request.kind, request.index, request.sub) == ("download", var.index, var.sub)
    assert len(request.data) == var.size
    assert var.decode(request.data) == value


@given(var_and_value(), st.integers(1, 127))
def test_sdo_upload_answer_round_trips(vv, node):
    var, value = vv
    assert co.parse_sdo(co.sdo_upload(node, var).data, from_server=False).kind == "upload"
    answer = co.parse_sdo(
        co.sdo_upload_ok(node, var.index, var.sub, var.encode(value)).data, from_server=True
    )
    assert answer.kind == "upload_ok" and var.decode(answer.data) == value


def test_known_byte_layouts():
    # Write 3 (profile velocity) to 0x6060:00 on node 5: 2F 60 60 00 03 00 00 00
    assert bytes(co.sdo_download(5, ds.MODES_OF_OPERATION, 3).data) == bytes.fromhex("2F60600003000000")
    assert bytes(co.sdo_upload(5, ds.STATUSWORD).data) == bytes.fromhex("4041600000000000")
    assert bytes(co.nmt(co.NmtCommand.START).data) == bytes([0x01, 0x00])
    assert co.heartbeat(9, co.NmtState.OPERATIONAL).arbitration_id == 0x709
    assert ds.TARGET_VELOCITY.mapping() == 0x60FF0020
    assert ds.CONTROLWORD.mapping() == 0x60400010


def test_abort_and_emcy_are_decoded():
    abort = co.parse_sdo(co.sdo_abort(0x585, 0x6060, 0, co.SdoAbortCode.READ_ONLY).data, from_server=True)
    assert abort.kind == "abort" and co.describe_abort(abort.abort_code) == "read only"
    assert co.describe_abort(0x12345678) == "abort code 0x12345678"
    msg = co.emcy(3, 0x2310, 0x01)
    assert msg.arbitration_id == 0x083 and co.parse_emcy(msg.data) == (0x2310, 0x01)
    assert ds.describe_emcy(0x2310) == "0x2310 continuous over-current"


def test_segmented_transfers_are_not_mistaken_for_expedited_ones():
    segmented_initiate = struct.pack("<BHBI", 0x21, 0x1008, 0, 20)
    assert co.parse_sdo(segmented_initiate, from_server=False).kind == "unsupported"
