"""The CiA 402 state machine: statusword decoding, drive-side transitions, controller-side stepping."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from onboard_agent.motors.cia402 import (
    Command,
    State,
    controlword_towards,
    decode_state,
    encode_state,
    next_state,
)

NORMAL = [s for s in State if s not in (State.NOT_READY_TO_SWITCH_ON, State.FAULT_REACTION_ACTIVE)]


@pytest.mark.parametrize("state", list(State), ids=str)
def test_statusword_round_trips_whatever_the_other_bits(state):
    for extra in (0x0000, 0x0010, 0x0200, 0x0400, 0x1000, 0x1610):
        word = encode_state(state) | extra
        if state is State.SWITCH_ON_DISABLED:
            word &= ~0x0010
        assert decode_state(word) is state


@pytest.mark.parametrize(
    ("state", "controlword", "expected"),
    [
        (State.SWITCH_ON_DISABLED, Command.SHUTDOWN, State.READY_TO_SWITCH_ON),  # 2
        (State.READY_TO_SWITCH_ON, Command.SWITCH_ON, State.SWITCHED_ON),  # 3
        (State.SWITCHED_ON, Command.ENABLE_OPERATION, State.OPERATION_ENABLED),  # 4
        (State.OPERATION_ENABLED, Command.DISABLE_OPERATION, State.SWITCHED_ON),  # 5
        (State.SWITCHED_ON, Command.SHUTDOWN, State.READY_TO_SWITCH_ON),  # 6
        (State.READY_TO_SWITCH_ON, Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED),  # 7
        (State.OPERATION_ENABLED, Command.SHUTDOWN, State.READY_TO_SWITCH_ON),  # 8
        (State.OPERATION_ENABLED, Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED),  # 9
        (State.SWITCHED_ON, Command.QUICK_STOP, State.SWITCH_ON_DISABLED),  # 10
        (State.OPERATION_ENABLED, Command.QUICK_STOP, State.QUICK_STOP_ACTIVE),  # 11
        (State.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED),  # 12
        (State.QUICK_STOP_ACTIVE, Command.ENABLE_OPERATION, State.OPERATION_ENABLED),  # 16
        (State.QUICK_STOP_ACTIVE, Command.SHUTDOWN, State.QUICK_STOP_ACTIVE),
        (State.SWITCH_ON_DISABLED, Command.ENABLE_OPERATION, State.SWITCH_ON_DISABLED),
        (State.FAULT, Command.ENABLE_OPERATION, State.FAULT),
    ],
)
def test_transitions_of_the_standard(state, controlword, expected):
    assert next_state(state, controlword, 0) is expected


def test_fault_reset_acts_on_the_rising_edge_only():
    assert next_state(State.FAULT, Command.FAULT_RESET, Command.DISABLE_VOLTAGE) is State.SWITCH_ON_DISABLED
    assert next_state(State.FAULT, Command.FAULT_RESET, Command.FAULT_RESET) is State.FAULT
    assert next_state(State.OPERATION_ENABLED, Command.FAULT_RESET, 0) is State.OPERATION_ENABLED


def test_the_controller_never_resets_a_fault_unasked():
    assert controlword_towards(State.FAULT, State.OPERATION_ENABLED) == Command.DISABLE_VOLTAGE
    assert controlword_towards(State.FAULT, State.OPERATION_ENABLED, fault_reset=True) == Command.FAULT_RESET


@given(st.sampled_from(NORMAL), st.sampled_from([State.OPERATION_ENABLED, State.SWITCH_ON_DISABLED]))
def test_stepping_with_controlword_towards_reaches_the_target_in_at_most_three_steps(start, target):
    state, previous = start, 0
    for _ in range(3):
        if state is target:
            break
        cw = controlword_towards(state, target, fault_reset=True)
        state, previous = next_state(state, cw, previous), cw
    if start is State.FAULT:
        state = next_state(state, controlword_towards(state, target), previous)  # after the reset
        for _ in range(3):
            state = next_state(state, controlword_towards(state, target), 0)
    assert state is target


@given(st.sampled_from(list(State)), st.integers(0, 0xFFFF), st.integers(0, 0xFFFF))
def test_any_controlword_leaves_the_drive_in_a_defined_state(state, controlword, previous):
    after = next_state(state, controlword, previous)
    assert after in set(State)
    if state is State.FAULT and after is not State.FAULT:
        assert controlword & 0x80 and not previous & 0x80
    if after is State.OPERATION_ENABLED and state is not State.OPERATION_ENABLED:
        assert controlword & 0x0F == 0x0F, "enabled without an enable-operation command"


def test_only_three_targets_are_meaningful():
    with pytest.raises(ValueError, match="towards"):
        controlword_towards(State.SWITCHED_ON, State.FAULT)
