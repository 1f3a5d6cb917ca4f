"""The CiA 402 drive profile: its objects, the power state machine, controlword commands and statusword bits.

Both sides of the bus use this module: ``CanDrives`` (the controller) picks the controlword that moves a drive
towards the state it wants from the statusword it reads (:func:`controlword_towards`); the drive emulator
applies a controlword to its state (:func:`next_state`). Keeping both in one place means the tests exercise
the transitions of the standard, not two private readings of it.

The state machine (transition numbers of CiA 402 / IEC 61800-7-201)::

    NOT_READY_TO_SWITCH_ON --1--> SWITCH_ON_DISABLED --2 shutdown--> READY_TO_SWITCH_ON
    READY_TO_SWITCH_ON --3 switch on--> SWITCHED_ON
    SWITCHED_ON --4 enable operation--> OPERATION_ENABLED --11 quick stop--> QUICK_STOP_ACTIVE
    QUICK_STOP_ACTIVE --16 enable operation--> OPERATION_ENABLED   (quick stop option codes 5..8)
    QUICK_STOP_ACTIVE --12 disable voltage--> SWITCH_ON_DISABLED
    any --13 fault--> FAULT_REACTION_ACTIVE --14--> FAULT
    FAULT --15 fault reset (rising edge of bit 7)--> SWITCH_ON_DISABLED
    and back: 5 disable operation, 6/8 shutdown, 7/9/10 disable voltage or quick stop.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum

from onboard_agent.motors.canopen import Var

CONTROLWORD = Var(0x6040, 0, "H")
STATUSWORD = Var(0x6041, 0, "H")
ERROR_CODE = Var(0x603F, 0, "H")
ABORT_CONNECTION_OPTION = Var(0x6007, 0, "h")
"""What the drive does when the controller's heartbeat stops: 0 nothing, 1 fault, 2 disable voltage,
3 quick stop."""
QUICK_STOP_OPTION = Var(0x605A, 0, "h")
MODES_OF_OPERATION = Var(0x6060, 0, "b")
MODES_OF_OPERATION_DISPLAY = Var(0x6061, 0, "b")
POSITION_ACTUAL = Var(0x6064, 0, "i")
VELOCITY_ACTUAL = Var(0x606C, 0, "i")
TARGET_POSITION = Var(0x607A, 0, "i")
PROFILE_VELOCITY = Var(0x6081, 0, "I")
PROFILE_ACCELERATION = Var(0x6083, 0, "I")
PROFILE_DECELERATION = Var(0x6084, 0, "I")
QUICK_STOP_DECELERATION = Var(0x6085, 0, "I")
TARGET_VELOCITY = Var(0x60FF, 0, "i")

DEVICE_PROFILE_402 = 402
"""The low 16 bits of object 0x1000 (device type) of a CiA 402 drive."""

ABORT_CONNECTION_QUICK_STOP = 3
QUICK_STOP_STAY = 6
"""Quick stop option: ramp down with the quick stop deceleration and stay in QUICK_STOP_ACTIVE."""


class Mode(IntEnum):
    PROFILE_POSITION = 1
    PROFILE_VELOCITY = 3


class State(StrEnum):
    NOT_READY_TO_SWITCH_ON = "not_ready_to_switch_on"
    SWITCH_ON_DISABLED = "switch_on_disabled"
    READY_TO_SWITCH_ON = "ready_to_switch_on"
    SWITCHED_ON = "switched_on"
    OPERATION_ENABLED = "operation_enabled"
    QUICK_STOP_ACTIVE = "quick_stop_active"
    FAULT_REACTION_ACTIVE = "fault_reaction_active"
    FAULT = "fault"


class Command(IntEnum):
    """Controlword values (bits 0 to 3 and 7)."""

    DISABLE_VOLTAGE = 0x00
    QUICK_STOP = 0x02
    SHUTDOWN = 0x06
    SWITCH_ON = 0x07
    DISABLE_OPERATION = 0x07
    ENABLE_OPERATION = 0x0F
    FAULT_RESET = 0x80


# Controlword bits beyond the command
CW_NEW_SETPOINT = 1 << 4
"""Profile position: a rising edge hands the drive a new target position."""
CW_CHANGE_SET_IMMEDIATELY = 1 << 5
CW_HALT = 1 << 8

# Statusword bits beyond the state
SW_VOLTAGE_ENABLED = 1 << 4
SW_WARNING = 1 << 7
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10
SW_SETPOINT_ACKNOWLEDGE = 1 << 12
"""Profile position: the drive has taken the new target position."""

_STATE_BITS: dict[State, int] = {
    State.NOT_READY_TO_SWITCH_ON: 0x00,
    State.SWITCH_ON_DISABLED: 0x40,
    State.READY_TO_SWITCH_ON: 0x21,
    State.SWITCHED_ON: 0x23,
    State.OPERATION_ENABLED: 0x27,
    State.QUICK_STOP_ACTIVE: 0x07,
    State.FAULT_REACTION_ACTIVE: 0x0F,
    State.FAULT: 0x08,
}


def decode_state(statusword: int) -> State:
    """The drive state a statusword reports (CiA 402 table of statusword bit patterns)."""
    low = statusword & 0x4F
    if low == 0x00:
        return State.NOT_READY_TO_SWITCH_ON
    if low == 0x40:
        return State.SWITCH_ON_DISABLED
    if low == 0x0F:
        return State.FAULT_REACTION_ACTIVE
    if low == 0x08:
        return State.FAULT
    for state in (
        State.READY_TO_SWITCH_ON,
        State.SWITCHED_ON,
        State.OPERATION_ENABLED,
        State.QUICK_STOP_ACTIVE,
    ):
        if statusword & 0x6F == _STATE_BITS[state]:
            return state
    return State.NOT_READY_TO_SWITCH_ON


def encode_state(state: State) -> int:
    """The state bits of a statusword (the drive side of :func:`decode_state`)."""
    return _STATE_BITS[state]


def _command_of(controlword: int) -> Command | None:
    if not controlword & 0x02:
        return Command.DISABLE_VOLTAGE
    if not controlword & 0x04:
        return Command.QUICK_STOP
    if not controlword & 0x01:
        return Command.SHUTDOWN
    if not controlword & 0x08:
        return Command.SWITCH_ON
    return Command.ENABLE_OPERATION


def next_state(state: State, controlword: int, previous_controlword: int) -> State:
    """The state a drive moves to when it receives ``controlword`` (drive side).

    Transitions that the drive takes by itself (1 after power-up, 14 when the fault reaction is over, and the
    end of a quick stop) are not here: they depend on time and motion, so the drive model takes them.
    """
    if state is State.FAULT:
        rising_reset = controlword & 0x80 and not previous_controlword & 0x80
        return State.SWITCH_ON_DISABLED if rising_reset else State.FAULT
    if state in (State.NOT_READY_TO_SWITCH_ON, State.FAULT_REACTION_ACTIVE):
        return state
    if controlword & 0x80:
        return state  # fault reset outside FAULT: no effect
    command = _command_of(controlword)
    if command is Command.DISABLE_VOLTAGE:
        return State.SWITCH_ON_DISABLED
    if state is State.QUICK_STOP_ACTIVE:
        return State.OPERATION_ENABLED if command is Command.ENABLE_OPERATION else state
    if command is Command.QUICK_STOP:
        return State.QUICK_STOP_ACTIVE if state is State.OPERATION_ENABLED else State.SWITCH_ON_DISABLED
    if state is State.SWITCH_ON_DISABLED:
        return State.READY_TO_SWITCH_ON if command is Command.SHUTDOWN else state
    if command is Command.SHUTDOWN:
        return State.READY_TO_SWITCH_ON
    if command is Command.SWITCH_ON:
        return State.SWITCHED_ON
    # ENABLE_OPERATION: from READY_TO_SWITCH_ON this is "switch on + enable operation" (3 then 4)
    return State.OPERATION_ENABLED


def controlword_towards(state: State, target: State, *, fault_reset: bool = False) -> int:
    """The controlword that moves a drive in ``state`` one step towards ``target`` (controller side).

    ``target`` is OPERATION_ENABLED (drive), QUICK_STOP_ACTIVE (stop now, keep torque) or SWITCH_ON_DISABLED
    (power off). A drive in FAULT only leaves it on a fault reset, which the caller must ask for: a fault is
    never reset behind the operator's back.
    """
    if state is State.FAULT:
        return Command.FAULT_RESET if fault_reset else Command.DISABLE_VOLTAGE
    if target is State.SWITCH_ON_DISABLED or state in (
        State.NOT_READY_TO_SWITCH_ON,
        State.FAULT_REACTION_ACTIVE,
    ):
        return Command.DISABLE_VOLTAGE
    if target is State.QUICK_STOP_ACTIVE:
        if state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE):
            return Command.QUICK_STOP
        return Command.DISABLE_VOLTAGE
    if target is not State.OPERATION_ENABLED:
        raise ValueError(f"cannot drive a CiA 402 state machine towards {target}")
    return {
        State.SWITCH_ON_DISABLED: Command.SHUTDOWN,
        State.READY_TO_SWITCH_ON: Command.SWITCH_ON,
    }.get(state, Command.ENABLE_OPERATION)


_EMCY_TEXT = {
    0x0000: "no error",
    0x2310: "continuous over-current",
    0x3210: "DC link over-voltage",
    0x3220: "DC link under-voltage",
    0x4310: "drive over-temperature",
    0x7121: "motor blocked",
    0x8130: "heartbeat error: the controller went silent",
    0x8611: "following error",
}


def describe_emcy(code: int) -> str:
    """A short text for an EMCY / 0x603F error code (CiA 301 and CiA 402 code tables)."""
    text = _EMCY_TEXT.get(code)
    return f"0x{code:04X} {text}" if text else f"error 0x{code:04X}"
