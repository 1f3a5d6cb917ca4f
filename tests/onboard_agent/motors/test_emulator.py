"""The emulated drive on its own (no bus, no thread, simulated time): SDO server, PDO rules, handshake."""

from __future__ import annotations

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_agent.motors import canopen as co
from onboard_agent.motors import cia402 as ds
from onboard_agent.motors.cia402 import Command, Mode, State
from onboard_agent.motors.emulator import EMCY_HEARTBEAT_ERROR, EmulatedDrive

NODE = 3
CONTROLLER = 0x7E


def sdo(drive: EmulatedDrive, msg: can.Message) -> co.SdoFrame:
    (reply,) = drive.handle(msg, 0.0)
    assert reply.arbitration_id == 0x580 + NODE
    return co.parse_sdo(reply.data, from_server=True)


def write(drive: EmulatedDrive, var: co.Var, value: int) -> co.SdoFrame:
    return sdo(drive, co.sdo_download(NODE, var, value))


def configured_velocity_drive(handshake_ms: int = 200) -> EmulatedDrive:
    """A drive set up as CanDrives sets up a traction drive, then started and enabled."""
    drive = EmulatedDrive(NODE)
    drive.boot(0.0)
    for var, value in [
        (ds.MODES_OF_OPERATION, Mode.PROFILE_VELOCITY),
        (ds.PROFILE_ACCELERATION, 1000),
        (ds.QUICK_STOP_DECELERATION, 10000),
        (co.CONSUMER_HEARTBEAT, (CONTROLLER << 16) | handshake_ms),
        (co.RPDO1_COB_ID, 0x200 + NODE | co.PDO_DISABLED),
        (co.Var(0x1600, 1, "I"), ds.CONTROLWORD.mapping()),
        (co.Var(0x1600, 2, "I"), ds.TARGET_VELOCITY.mapping()),
        (co.RPDO1_MAPPING, 2),
        (co.RPDO1_COB_ID, 0x200 + NODE),
    ]:
        assert write(drive, var, value).kind == "download_ok", var
    drive.handle(co.nmt(co.NmtCommand.START, NODE), 0.0)
    for cw in (Command.SHUTDOWN, Command.SWITCH_ON, Command.ENABLE_OPERATION):
        drive.handle(rpdo(cw, 0), 0.0)
    assert drive.state is State.OPERATION_ENABLED
    return drive


def rpdo(controlword: int, target: int) -> can.Message:
    return co.frame(0x200 + NODE, ds.CONTROLWORD.encode(controlword) + ds.TARGET_VELOCITY.encode(target))


def test_boot_up_message_and_pre_operational():
    drive = EmulatedDrive(NODE)
    (boot,) = drive.boot(0.0)
    assert boot.arbitration_id == 0x700 + NODE and bytes(boot.data) == b"\x00"
    assert drive.nmt is co.NmtState.PRE_OPERATIONAL and drive.state is State.SWITCH_ON_DISABLED


def test_sdo_server_reads_writes_and_refuses_with_the_right_abort_codes():
    drive = EmulatedDrive(NODE)
    drive.boot(0.0)
    device = sdo(drive, co.sdo_upload(NODE, co.DEVICE_TYPE))
    assert device.kind == "upload_ok" and co.DEVICE_TYPE.decode(device.data) & 0xFFFF == 402
    assert write(drive, ds.MODES_OF_OPERATION, Mode.PROFILE_POSITION).kind == "download_ok"
    assert (
        ds.MODES_OF_OPERATION_DISPLAY.decode(
            sdo(drive, co.sdo_upload(NODE, ds.MODES_OF_OPERATION_DISPLAY)).data
        )
        == 1
    )
    cases = [
        (co.sdo_download(NODE, ds.STATUSWORD, 0), co.SdoAbortCode.READ_ONLY),
        (co.sdo_upload(NODE, co.Var(0x2000, 0, "I")), co.SdoAbortCode.OBJECT_DOES_NOT_EXIST),
        (co.sdo_upload(NODE, co.Var(0x6040, 7, "H")), co.SdoAbortCode.SUBINDEX_DOES_NOT_EXIST),
        (co.sdo_download(NODE, co.Var(0x6040, 0, "I"), 6), co.SdoAbortCode.LENGTH_MISMATCH),
        (co.sdo_download(NODE, ds.MODES_OF_OPERATION, 42), co.SdoAbortCode.VALUE_OUT_OF_RANGE),
        # re-mapping a PDO that is still valid
        (
            co.sdo_download(NODE, co.Var(0x1600, 1, "I"), ds.CONTROLWORD.mapping()),
            co.SdoAbortCode.WRONG_DEVICE_STATE,
        ),
    ]
    for request, code in cases:
        reply = sdo(drive, request)
        assert (reply.kind, reply.abort_code) == ("abort", code), request


def test_mapping_an_object_that_cannot_be_mapped_is_refused():
    drive = EmulatedDrive(NODE)
    drive.boot(0.0)
    write(drive, co.RPDO1_COB_ID, 0x200 + NODE | co.PDO_DISABLED)
    write(drive, co.Var(0x1600, 1, "I"), ds.STATUSWORD.mapping())  # read-only: not receivable
    reply = write(drive, co.RPDO1_MAPPING, 1)
    assert (reply.kind, reply.abort_code) == ("abort", co.SdoAbortCode.CANNOT_MAP)


def test_pdos_and_sync_are_ignored_until_nmt_start():
    drive = EmulatedDrive(NODE)
    drive.boot(0.0)
    assert drive.handle(co.sync(), 0.0) == []
    drive.handle(co.frame(0x200 + NODE, b"\x06\x00\x00\x00\x00\x00"), 0.0)
    assert drive.state is State.SWITCH_ON_DISABLED


def test_velocity_ramps_at_the_profile_acceleration():
    drive = configured_velocity_drive()
    drive.handle(rpdo(Command.ENABLE_OPERATION, 1000), 0.0)
    drive.tick(0.5, 0.5)
    assert drive.velocity == pytest.approx(500.0)
    drive.tick(1.5, 1.0)
    assert drive.velocity == pytest.approx(1000.0)


def test_handshake_quick_stops_when_the_controller_heartbeat_stops():
    drive = configured_velocity_drive(handshake_ms=200)
    drive.handle(rpdo(Command.ENABLE_OPERATION, 1000), 0.0)
    drive.handle(co.heartbeat(CONTROLLER, co.NmtState.OPERATIONAL), 0.0)
    t, sent = 0.0, []
    while t < 1.0:  # heartbeats every 20 ms until t = 0.5 s, then silence
        t = round(t + 0.001, 3)
        if t <= 0.5 and round(t * 1000) % 20 == 0:
            drive.handle(co.heartbeat(CONTROLLER, co.NmtState.OPERATIONAL), t)
        sent += [(t, m) for m in drive.tick(t, 0.001)]
        if drive.velocity == 0.0 and t > 0.5:
            break
    emcy = [(when, m) for when, m in sent if m.arbitration_id == 0x80 + NODE]
    assert len(emcy) == 1 and co.parse_emcy(emcy[0][1].data)[0] == EMCY_HEARTBEAT_ERROR
    tripped_at = emcy[0][0]
    assert 0.7 < tripped_at <= 0.701, "the drive must trip just after 200 ms of silence"
    assert drive.state is State.QUICK_STOP_ACTIVE
    assert t - tripped_at <= 0.1 + 0.002, "1000 rpm at 10000 rpm/s should stop within 0.1 s"


def test_a_drive_is_not_watched_before_the_first_controller_heartbeat():
    drive = configured_velocity_drive()
    for step in range(1, 1000):
        drive.tick(step * 0.001, 0.001)
    assert drive.state is State.OPERATION_ENABLED and drive.handshake_trips == 0


_ops = st.one_of(
    st.tuples(
        st.just("cw"), st.sampled_from(list(Command)) | st.integers(0, 0x01FF), st.integers(-3000, 3000)
    ),
    st.tuples(st.just("tick"), st.floats(0.001, 0.3)),
    st.tuples(st.just("fault"), st.booleans()),
    st.tuples(st.just("nmt"), st.sampled_from(list(co.NmtCommand))),
    st.tuples(st.just("heartbeat")),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(_ops, max_size=60))
def test_random_command_sequences_never_leave_a_drive_in_an_undefined_state(ops):
    drive = configured_velocity_drive()
    now = 0.0
    for op in ops:
        if op[0] == "cw":
            drive.handle(rpdo(op[1], op[2]), now)
        elif op[0] == "tick":
            now += op[1]
            drive.tick(now, op[1])
        elif op[0] == "fault":
            drive.inject_fault(0x2310, persistent=op[1])
        elif op[0] == "nmt":
            drive.handle(co.nmt(op[1], NODE), now)
        else:
            drive.handle(co.heartbeat(CONTROLLER, co.NmtState.OPERATIONAL), now)
        assert drive.state in set(State)
        assert drive.nmt in set(co.NmtState)
        assert ds.decode_state(drive.statusword()) is drive.state
        if drive.state not in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE):
            drive.tick(now, 0.0)
            assert drive.velocity == 0.0, f"a {drive.state} drive is turning"
