"""SimulatedDrives: commands in, the same commands (limited) out, and the handshake in simulated time."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_agent.motors import DeckHeightError, MotorConfig, MotorError, MotorInterface, SimulatedDrives
from onboard_agent.motors.cia402 import State

PERIOD = 0.02


@pytest.fixture
def drives() -> SimulatedDrives:
    d = SimulatedDrives(MotorConfig())
    d.start()
    return d


def test_reports_what_it_was_told_within_the_limits(drives):
    assert isinstance(drives, MotorInterface)
    drives.set_wheel_speeds([1.5, 1.6, 1.4, 1.5])
    drives.set_steering_angle(math.radians(10))
    drives.set_deck_height(12.5)
    drives.set_blade(True)
    s = drives.status()
    assert s.wheel_speeds_mps == (1.5, 1.6, 1.4, 1.5)
    assert math.degrees(s.steering_rad) == pytest.approx(10)
    assert s.deck_height_cm == 12.5 and s.blade_on and s.ready
    assert [d.target for d in s.drives[:4]] == [1.5, 1.6, 1.4, 1.5]

    drives.set_wheel_speeds([10, -10, 0, 0])
    drives.set_steering_angle(-2.0)
    s = drives.status()
    assert s.wheel_speeds_mps[:2] == (3.0, -3.0)
    assert s.steering_rad == pytest.approx(-math.radians(30))


def test_stop_zeroes_traction_and_blade_but_keeps_steering_and_deck(drives):
    drives.set_wheel_speeds([1.5] * 4)
    drives.set_blade(True)
    drives.set_steering_angle(0.1)
    drives.set_deck_height(15)
    drives.stop()
    s = drives.status()
    assert s.wheel_speeds_mps == (0.0, 0.0, 0.0, 0.0) and not s.blade_on
    assert s.steering_rad == pytest.approx(0.1) and s.deck_height_cm == 15 and s.ready


def test_invalid_commands_are_refused(drives):
    with pytest.raises(DeckHeightError, match="31 cm is out of range"):
        drives.set_deck_height(31)
    with pytest.raises(ValueError, match="finite"):
        drives.set_wheel_speeds([math.inf, 0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        drives.set_steering_angle(math.nan)
    with pytest.raises(MotorError, match="not started"):
        SimulatedDrives().set_blade(True)


def test_the_handshake_quick_stops_a_hung_loop_within_its_timeout_in_simulated_time(drives):
    timeout = drives.config.handshake_timeout_ms / 1000
    now = 0.0
    for _ in range(50):
        drives.heartbeat(now)
        drives.check(now)
        now += PERIOD
    drives.set_wheel_speeds([1.5] * 4)
    drives.set_blade(True)
    hung_at = now - PERIOD  # the last heartbeat
    while drives.status().ready:
        drives.check(now)  # the simulator keeps stepping; the loop does not
        now = round(now + 0.001, 6)
        assert now - hung_at < 1.0
    stopped_after = now - 0.001 - hung_at
    assert timeout < stopped_after <= timeout + 0.002
    s = drives.status()
    assert s.wheel_speeds_mps == (0.0, 0.0, 0.0, 0.0) and not s.blade_on
    assert s.drives[0].state is State.QUICK_STOP_ACTIVE
    assert "controller heartbeat lost" in s.faults[0]

    drives.set_wheel_speeds([1.0] * 4)
    assert drives.status().wheel_speeds_mps == (0.0, 0.0, 0.0, 0.0), "moved although quick-stopped"
    drives.reset_faults()
    drives.heartbeat(now)
    drives.set_wheel_speeds([1.0] * 4)
    assert drives.status().ready and drives.status().wheel_speeds_mps[0] == 1.0


def test_injected_fault_and_reset(drives):
    drives.set_wheel_speeds([1.0] * 4)
    drives.inject_fault("traction_fl over-current")
    s = drives.status()
    assert not s.ready and s.faults == ("traction_fl over-current",) and s.wheel_speeds_mps[0] == 0.0
    drives.reset_faults()
    assert drives.status().ready and drives.status().faults == ()


_calls = st.one_of(
    st.tuples(st.just("wheels"), st.lists(st.floats(-10, 10), min_size=4, max_size=4)),
    st.tuples(st.just("steer"), st.floats(-2, 2)),
    st.tuples(st.just("deck"), st.floats(0, 40)),
    st.tuples(st.just("blade"), st.booleans()),
    st.tuples(st.just("stop")),
    st.tuples(st.just("quick_stop")),
    st.tuples(st.just("reset")),
    st.tuples(st.just("beat"), st.floats(0.0, 0.5)),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(_calls, max_size=50))
def test_random_command_sequences_keep_the_drives_within_limits(calls):
    drives = SimulatedDrives()
    drives.start()
    cfg, now = drives.config, 0.0
    for call in calls:
        name = call[0]
        if name == "wheels":
            drives.set_wheel_speeds(call[1])
        elif name == "steer":
            drives.set_steering_angle(call[1])
        elif name == "deck":
            if cfg.deck_min_cm <= call[1] <= cfg.deck_max_cm:
                drives.set_deck_height(call[1])
            else:
                with pytest.raises(DeckHeightError):
                    drives.set_deck_height(call[1])
        elif name == "blade":
            drives.set_blade(call[1])
        elif name == "beat":
            now += call[1]
            drives.check(now)
            drives.heartbeat(now)
        else:
            {"stop": drives.stop, "quick_stop": drives.quick_stop, "reset": drives.reset_faults}[name]()
        s = drives.status()
        assert all(abs(v) <= cfg.max_wheel_speed_mps for v in s.wheel_speeds_mps)
        assert abs(s.steering_rad) <= cfg.max_steering_rad
        assert cfg.deck_min_cm <= s.deck_height_cm <= cfg.deck_max_cm
        if not s.ready:
            assert s.wheel_speeds_mps == (0.0, 0.0, 0.0, 0.0) and not s.blade_on
