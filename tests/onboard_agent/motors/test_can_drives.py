"""CanDrives drives the emulated CiA 402 drives: bring-up, set-points, stop, faults and the handshake."""

from __future__ import annotations

import math

import pytest
from motor_rig import CONFIG, wait_until

from onboard_agent.motors import CanDrives, DeckHeightError, MotorError, MotorInterface, parse_channel
from onboard_agent.motors.cia402 import Mode, State
from onboard_agent.motors.emulator import EMCY_OVERCURRENT, DriveEmulator

TRACTION = (1, 2, 3, 4)
ALL = tuple(range(1, 10))


def test_bring_up_enables_all_nine_drives_in_their_modes_without_moving_anything(rig):
    emu, drives, _ = rig
    assert isinstance(drives, MotorInterface)
    status = drives.status()
    assert status.ready and status.faults == ()
    assert [d.state for d in status.drives] == [State.OPERATION_ENABLED] * 9
    for node in ALL:
        snap = emu.drive(node)
        assert snap.nmt.name == "OPERATIONAL"
        assert snap.mode == (Mode.PROFILE_VELOCITY if node in TRACTION else Mode.PROFILE_POSITION)
    assert status.deck_height_cm == pytest.approx(20.0), "the deck moved at bring-up"
    assert status.wheel_speeds_mps == (0.0, 0.0, 0.0, 0.0) and not status.blade_on


def test_drive_actual_values_follow_the_set_points(rig):
    emu, drives, _ = rig
    speeds = (1.5, 1.6, -0.5, 1.2)
    drives.set_wheel_speeds(speeds)
    drives.set_steering_angle(math.radians(12.0))
    drives.set_deck_height(10.0)
    drives.set_blade(True)

    def arrived() -> bool:
        s = drives.status()
        return (
            all(abs(a - b) < 0.01 for a, b in zip(s.wheel_speeds_mps, speeds, strict=True))
            and abs(math.degrees(s.steering_rad) - 12.0) < 0.05
            and abs(s.deck_height_cm - 10.0) < 0.01
            and s.blade_on
        )

    assert wait_until(arrived), drives.status()
    # The drive itself got motor rpm: wheel speed / (2 pi r) * 60 * gear ratio.
    assert emu.drive(1).target_velocity == round(1.5 / (2 * math.pi * 0.30) * 60 * 25)
    assert emu.drive(3).velocity < 0, "reverse set-point did not reach the rear left wheel"

    drives.set_steering_angle(math.radians(-8.0))  # a second set-point: the profile position handshake again
    assert wait_until(lambda: abs(math.degrees(drives.status().steering_rad) + 8.0) < 0.05)


def test_commands_are_limited_and_bad_deck_heights_rejected_before_anything_moves(rig):
    _, drives, _ = rig
    drives.set_wheel_speeds([9.0, 9.0, -9.0, -9.0])
    drives.set_steering_angle(math.radians(80))
    assert wait_until(lambda: abs(drives.status().wheel_speeds_mps[0] - CONFIG.max_wheel_speed_mps) < 0.01)
    assert wait_until(lambda: abs(math.degrees(drives.status().steering_rad) - 30.0) < 0.05)
    for bad in (7.9, 30.5, -1.0, math.nan):
        with pytest.raises(DeckHeightError, match="8 to 30 cm"):
            drives.set_deck_height(bad)
    with pytest.raises(ValueError, match="4 wheel speeds"):
        drives.set_wheel_speeds([1.0, 1.0])
    assert drives.status().deck_height_cm == pytest.approx(20.0)


def test_stop_brings_traction_to_zero_and_the_blade_off_quickly_and_drives_stay_enabled(rig):
    emu, drives, _ = rig
    drives.set_wheel_speeds([1.5] * 4)
    drives.set_blade(True)
    assert wait_until(lambda: drives.status().blade_on and drives.status().wheel_speeds_mps[0] > 1.49)
    drives.stop()
    # 1200 rpm at 8000 rpm/s is 0.15 s; allow generous real time for the thread scheduling.
    assert wait_until(lambda: all(emu.drive(n).velocity == 0 for n in TRACTION), timeout_s=10.0)
    assert wait_until(lambda: not drives.status().blade_on, timeout_s=10.0)
    assert drives.status().ready
    drives.set_wheel_speeds([0.5] * 4)
    assert wait_until(lambda: drives.status().wheel_speeds_mps[0] > 0.49)


def test_a_drive_fault_is_reported_and_cleared_by_a_fault_reset(rig):
    emu, drives, _ = rig
    drives.set_wheel_speeds([1.0] * 4)
    emu.inject_fault(2, EMCY_OVERCURRENT)
    assert wait_until(lambda: not drives.status().ready)
    assert wait_until(lambda: drives.status().drives[1].state is State.FAULT)
    (fault,) = drives.status().faults
    assert "traction_fr (node 2)" in fault and "over-current" in fault

    drives.reset_faults()
    assert wait_until(lambda: drives.status().ready), drives.status().faults
    assert emu.drive(2).error_code == 0
    assert emu.drive(2).target_velocity == 0, "a fault reset must not resume the old speed"


def test_a_fault_whose_cause_persists_stays_until_the_cause_is_gone(rig):
    emu, drives, _ = rig
    emu.inject_fault(5, 0x7121, persistent=True)
    assert wait_until(lambda: drives.status().drives[4].state is State.FAULT)
    drives.reset_faults()
    assert not wait_until(lambda: drives.status().ready, timeout_s=0.3)
    assert "motor blocked" in drives.status().faults[0]
    emu.clear_fault_cause(5)
    drives.reset_faults()
    assert wait_until(lambda: drives.status().ready)


def test_drives_quick_stop_by_themselves_when_the_control_loop_hangs(rig):
    emu, drives, loop = rig
    drives.set_wheel_speeds([1.5] * 4)
    assert wait_until(lambda: all(emu.drive(n).velocity > 1000 for n in TRACTION))
    loop.hang()
    # handshake timeout 200 ms, then a quick stop ramp of 0.1 s: well within 1 s.
    assert wait_until(lambda: all(emu.drive(n).velocity == 0 for n in TRACTION), timeout_s=10.0)
    assert all(emu.drive(n).state is State.QUICK_STOP_ACTIVE for n in ALL)
    assert all(emu.drive(n).handshake_trips == 1 for n in ALL)

    loop.resume()
    assert wait_until(lambda: len(drives.status().faults) == 9)
    assert "heartbeat error" in drives.status().faults[0]
    assert not drives.status().ready, "drives must not re-enable by themselves after a handshake trip"
    drives.reset_faults()
    assert wait_until(lambda: drives.status().ready)
    drives.set_wheel_speeds([0.3] * 4)
    assert wait_until(lambda: drives.status().wheel_speeds_mps[3] > 0.29)


def test_quick_stop_holds_every_drive_until_reset(rig):
    emu, drives, _ = rig
    drives.set_wheel_speeds([1.0] * 4)
    drives.quick_stop()
    assert wait_until(lambda: all(emu.drive(n).state is State.QUICK_STOP_ACTIVE for n in ALL))
    drives.set_wheel_speeds([1.0] * 4)
    assert wait_until(lambda: all(emu.drive(n).velocity == 0 for n in TRACTION), timeout_s=10.0)
    assert not drives.status().ready
    drives.reset_faults()
    assert wait_until(lambda: drives.status().ready)


def test_a_drive_that_goes_silent_is_reported_offline(rig):
    emu, drives, _ = rig
    emu.set_connected(7, False)
    assert wait_until(lambda: not drives.status().drives[6].online, timeout_s=10.0)
    status = drives.status()
    assert not status.ready
    assert any("deck_lift_fr (node 7): no heartbeat" in f for f in status.faults)


def test_start_fails_clearly_when_a_drive_is_missing(channel):
    with DriveEmulator(channel, node_ids=range(1, 9)):
        # long enough for the eight present drives to boot on a loaded machine: only node 9 is named
        drives = CanDrives(f"virtual:{channel}", CONFIG, bringup_timeout_s=3.0)
        with pytest.raises(MotorError, match=r"did not boot: blade_clutch \(node 9\)"):
            drives.start()


def test_a_drive_faulted_before_bring_up_fails_start_unless_told_to_reset(channel):
    with DriveEmulator.for_config(channel, CONFIG) as emu:
        emu.inject_fault(6, 0x4310)
        drives = CanDrives(f"virtual:{channel}", CONFIG)
        with pytest.raises(
            MotorError, match=r"deck_lift_fl \(node 6\) fault \(0x4310 drive over-temperature\)"
        ):
            drives.start()
        drives.start(reset_faults=True)
        try:
            assert drives.status().ready
        finally:
            drives.close()


def test_commands_before_start_are_refused(channel):
    drives = CanDrives(f"virtual:{channel}", CONFIG)
    with pytest.raises(MotorError, match="not started"):
        drives.set_wheel_speeds([0.0] * 4)


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("socketcan:can0", ("socketcan", "can0")),
        ("virtual:sim", ("virtual", "sim")),
        ("can1", ("socketcan", "can1")),
    ],
)
def test_channel_strings(spec, expected):
    assert parse_channel(spec) == expected


def test_malformed_channel_string_is_rejected():
    with pytest.raises(ValueError, match="INTERFACE:CHANNEL"):
        parse_channel("socketcan:")
