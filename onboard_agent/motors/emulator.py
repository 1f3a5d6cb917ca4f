"""An emulator of the mower's CiA 402 drives on a python-can bus, to test ``CanDrives`` without hardware.

Each :class:`EmulatedDrive` is a CANopen node with an object dictionary that answers expedited SDOs, follows
NMT, accepts any PDO mapping of its objects, takes set-points from its RPDO, sends its TPDO after each SYNC,
produces heartbeats, and follows the CiA 402 state machine (:mod:`onboard_agent.motors.cia402`) with simple
motion: velocity ramps at the profile acceleration, positions move at the profile velocity, quick stops ramp
down at the quick stop deceleration.

It also implements the paper's handshake (section II.3, interface 4: detect that the controller crashed and
act): the drive consumes the controller's heartbeat (object 0x1016) and, when it has been silent for longer
than the configured time, sends an EMCY (0x8130, heartbeat error) and takes the action of object 0x6007
(default: quick stop, velocity to 0, position held).

:class:`DriveEmulator` puts several nodes on one bus and runs them in a thread; tests use the in-process
``virtual`` interface, where buses opened with the same channel name see each other's frames; separate
processes share a ``socketcand`` bus (:mod:`onboard_agent.sim.can_hub`).
"""

from __future__ import annotations

import contextlib
import copy
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass

import can

from onboard_agent.canbus import open_bus
from onboard_agent.motors import canopen as co
from onboard_agent.motors import cia402 as ds
from onboard_agent.motors.cia402 import Mode, State
from onboard_agent.motors.config import MotorConfig, Role
from onboard_agent.watchdog import Watchdog

EMCY_HEARTBEAT_ERROR = co.EMCY_HEARTBEAT_ERROR
EMCY_OVERCURRENT = 0x2310
ERROR_REGISTER_GENERIC = 0x01
ERROR_REGISTER_COMMUNICATION = 0x10

_MAX_MAPPED = 4

# The object dictionary: (variable, default value, writable).
_COMMUNICATION: list[tuple[co.Var, int, bool]] = [
    (co.DEVICE_TYPE, 0x0002_0000 | ds.DEVICE_PROFILE_402, False),
    (co.ERROR_REGISTER, 0, False),
    (co.CONSUMER_HEARTBEAT.at(0), 1, False),
    (co.CONSUMER_HEARTBEAT, 0, True),
    (co.PRODUCER_HEARTBEAT_MS, 0, True),
    (co.RPDO1_COB_ID, co.RPDO1_BASE, True),  # + node id, see _reset_communication
    (co.TPDO1_COB_ID, co.TPDO1_BASE, True),
    (co.RPDO1_TRANSMISSION, co.TRANSMISSION_ASYNC, True),
    (co.RPDO1_MAPPING, 0, True),
    (co.TPDO1_TRANSMISSION, co.TRANSMISSION_SYNC, True),
    (co.TPDO1_MAPPING, 0, True),
    *[(co.Var(0x1600, i, "I"), 0, True) for i in range(1, _MAX_MAPPED + 1)],
    *[(co.Var(0x1A00, i, "I"), 0, True) for i in range(1, _MAX_MAPPED + 1)],
]
_PROFILE: list[tuple[co.Var, int, bool]] = [
    (ds.CONTROLWORD, 0, True),
    (ds.STATUSWORD, 0, False),
    (ds.ERROR_CODE, 0, False),
    (ds.ABORT_CONNECTION_OPTION, ds.ABORT_CONNECTION_QUICK_STOP, True),
    (ds.QUICK_STOP_OPTION, ds.QUICK_STOP_STAY, True),
    (ds.MODES_OF_OPERATION, 0, True),
    (ds.MODES_OF_OPERATION_DISPLAY, 0, False),
    (ds.POSITION_ACTUAL, 0, False),
    (ds.VELOCITY_ACTUAL, 0, False),
    (ds.TARGET_POSITION, 0, True),
    (ds.PROFILE_VELOCITY, 10000, True),
    (ds.PROFILE_ACCELERATION, 2000, True),
    (ds.PROFILE_DECELERATION, 2000, True),
    (ds.QUICK_STOP_DECELERATION, 10000, True),
    (ds.TARGET_VELOCITY, 0, True),
]


@dataclass(frozen=True)
class DriveSnapshot:
    """What a test may look at: the drive as it is, not as it reports itself."""

    node_id: int
    nmt: co.NmtState
    state: State
    mode: int
    controlword: int
    target_velocity: int
    target_position: int
    velocity: float
    position: float
    error_code: int
    handshake_trips: int


class EmulatedDrive:
    """One CiA 402 node. :meth:`handle` and :meth:`tick` return the frames it sends; no I/O, no clock."""

    def __init__(self, node_id: int, *, position: int = 0) -> None:
        self.node_id = node_id
        self.connected = True
        self.handshake_trips = 0
        self._persistent_fault = False
        self.position = float(position)
        self._reset_node()

    # -- life cycle -----------------------------------------------------------------------------------------

    def _reset_node(self) -> None:
        self._vars = {var.key: var for var, _, _ in _COMMUNICATION + _PROFILE}
        self._writable = {var.key for var, _, writable in _COMMUNICATION + _PROFILE if writable}
        self.od = {var.key: value for var, value, _ in _COMMUNICATION + _PROFILE}
        self.state = State.NOT_READY_TO_SWITCH_ON
        self.velocity = 0.0
        self._setpoint = self.position  # a reset does not move the mechanics
        self._setpoint_ack = False
        self._previous_cw = 0
        self._pending_emcy_reset = False
        self._reset_communication()

    def _reset_communication(self) -> None:
        for var, value, _ in _COMMUNICATION:
            self.od[var.key] = value
        self.od[co.RPDO1_COB_ID.key] += self.node_id
        self.od[co.TPDO1_COB_ID.key] += self.node_id
        self.nmt = co.NmtState.BOOT_UP
        self._handshake: Watchdog | None = None
        self._next_heartbeat: float | None = None

    def boot(self, now: float) -> list[can.Message]:
        """Power-up or reset: send the boot-up message and enter PRE-OPERATIONAL."""
        self.nmt = co.NmtState.PRE_OPERATIONAL
        if self.state is State.NOT_READY_TO_SWITCH_ON:
            self.state = State.SWITCH_ON_DISABLED  # transition 1: self-test done
        self._next_heartbeat = now
        return [co.heartbeat(self.node_id, co.NmtState.BOOT_UP)]

    # -- faults (test hooks) ------------------------------------------------------------------------------

    def inject_fault(self, error_code: int, *, persistent: bool) -> list[can.Message]:
        self._persistent_fault = persistent
        self.state = State.FAULT_REACTION_ACTIVE
        self.od[ds.ERROR_CODE.key] = error_code
        self.od[co.ERROR_REGISTER.key] |= ERROR_REGISTER_GENERIC
        return [co.emcy(self.node_id, error_code, self.od[co.ERROR_REGISTER.key])]

    def clear_fault_cause(self) -> None:
        self._persistent_fault = False

    # -- bus traffic ----------------------------------------------------------------------------------------

    def handle(self, msg: can.Message, now: float) -> list[can.Message]:
        if not self.connected or msg.is_extended_id or msg.is_remote_frame:
            return []
        cob_id, data = msg.arbitration_id, bytes(msg.data)
        if cob_id == co.NMT_ID and len(data) >= 2 and data[1] in (0, self.node_id):
            return self._nmt(co.NmtCommand(data[0]), now) if data[0] in set(co.NmtCommand) else []
        if cob_id == co.SDO_REQUEST_BASE + self.node_id and self.nmt in _SDO_STATES:
            return [self._sdo(data)]
        if self.nmt is not co.NmtState.OPERATIONAL:
            return self._consume_heartbeat(cob_id, data, now)
        if cob_id == co.SYNC_ID:
            return self._on_sync()
        if cob_id == self.od[co.RPDO1_COB_ID.key]:
            self._write_mapped(co.RPDO1_MAPPING.index, data)
            return []
        return self._consume_heartbeat(cob_id, data, now)

    def _consume_heartbeat(self, cob_id: int, data: bytes, now: float) -> list[can.Message]:
        producer, timeout_ms = divmod(self.od[co.CONSUMER_HEARTBEAT.key], 1 << 16)
        if timeout_ms and producer and cob_id == co.HEARTBEAT_BASE + producer and data:
            if self._handshake is None or self._handshake.timeout_s != timeout_ms / 1000.0:
                self._handshake = Watchdog(timeout_ms / 1000.0)
            self._handshake.kick(now)
        return []

    def tick(self, now: float, dt: float) -> list[can.Message]:
        """Advance motion by ``dt`` seconds and run the timers."""
        out: list[can.Message] = []
        self._move(dt)
        if not self.connected:
            return out
        if self._handshake is not None and self._handshake.expired(now):
            self._handshake.disarm()
            out += self._connection_lost()
        if self.state is State.FAULT_REACTION_ACTIVE and self.velocity == 0.0:
            self.state = State.FAULT  # transition 14
        period_ms = self.od[co.PRODUCER_HEARTBEAT_MS.key]
        if period_ms and self._next_heartbeat is not None and now >= self._next_heartbeat:
            out.append(co.heartbeat(self.node_id, self.nmt))
            self._next_heartbeat = max(self._next_heartbeat + period_ms / 1000.0, now)
        return out

    def _connection_lost(self) -> list[can.Message]:
        self.handshake_trips += 1
        self.od[co.ERROR_REGISTER.key] |= ERROR_REGISTER_COMMUNICATION
        out = [co.emcy(self.node_id, EMCY_HEARTBEAT_ERROR, self.od[co.ERROR_REGISTER.key])]
        option = self.od[ds.ABORT_CONNECTION_OPTION.key]
        if option == 1:
            out += self.inject_fault(EMCY_HEARTBEAT_ERROR, persistent=False)
        elif option == 2:
            self.state = State.SWITCH_ON_DISABLED
        elif option == 3 and self.state is State.OPERATION_ENABLED:
            self.state = State.QUICK_STOP_ACTIVE
        return out

    def _nmt(self, command: co.NmtCommand, now: float) -> list[can.Message]:
        was_operational = self.nmt is co.NmtState.OPERATIONAL
        if command is co.NmtCommand.RESET_NODE:
            self._reset_node()
            return self.boot(now)
        if command is co.NmtCommand.RESET_COMMUNICATION:
            self._reset_communication()
            out = self.boot(now)
        elif command is co.NmtCommand.START:
            self.nmt = co.NmtState.OPERATIONAL
            return []
        elif command is co.NmtCommand.STOP:
            self.nmt = co.NmtState.STOPPED
            out = []
        else:
            self.nmt = co.NmtState.PRE_OPERATIONAL
            out = []
        if was_operational and self.state is State.OPERATION_ENABLED:
            out = self._connection_lost() + out
        return out

    # -- SDO server -----------------------------------------------------------------------------------------

    def _sdo(self, data: bytes) -> can.Message:
        request = co.parse_sdo(data, from_server=False)
        key = (request.index, request.sub)
        reply_id = co.SDO_RESPONSE_BASE + self.node_id

        def abort(code: co.SdoAbortCode) -> can.Message:
            return co.sdo_abort(reply_id, request.index, request.sub, code)

        if request.kind not in ("download", "upload"):
            return abort(co.SdoAbortCode.COMMAND_NOT_VALID)
        var = self._vars.get(key)
        if var is None:
            known_index = any(index == request.index for index, _ in self._vars)
            return abort(
                co.SdoAbortCode.SUBINDEX_DOES_NOT_EXIST
                if known_index
                else co.SdoAbortCode.OBJECT_DOES_NOT_EXIST
            )
        if request.kind == "upload":
            if key == ds.STATUSWORD.key:
                self.od[key] = self.statusword()
            return co.sdo_upload_ok(self.node_id, request.index, request.sub, var.encode(self.od[key]))
        if key not in self._writable:
            return abort(co.SdoAbortCode.READ_ONLY)
        if len(request.data) != var.size:
            return abort(co.SdoAbortCode.LENGTH_MISMATCH)
        code = self._write(var, var.decode(request.data))
        if code is not None:
            return abort(code)
        return co.sdo_download_ok(self.node_id, request.index, request.sub)

    def _write(self, var: co.Var, value: int, *, apply: bool = True) -> co.SdoAbortCode | None:
        if var.index in (0x1600, 0x1A00):
            code = self._check_mapping_write(var, value)
            if code is not None:
                return code
        if var.key == ds.MODES_OF_OPERATION.key:
            if value not in set(Mode):
                return co.SdoAbortCode.VALUE_OUT_OF_RANGE
            if self.state is State.OPERATION_ENABLED and value != self.od[var.key]:
                return co.SdoAbortCode.WRONG_DEVICE_STATE
            self.od[ds.MODES_OF_OPERATION_DISPLAY.key] = value
        self.od[var.key] = value
        if apply and var.key == ds.CONTROLWORD.key:
            self._apply_controlword(value)
        return None

    def _check_mapping_write(self, var: co.Var, value: int) -> co.SdoAbortCode | None:
        cob_key = co.RPDO1_COB_ID.key if var.index == 0x1600 else co.TPDO1_COB_ID.key
        if not self.od[cob_key] & co.PDO_DISABLED:
            return co.SdoAbortCode.WRONG_DEVICE_STATE  # the PDO must be disabled while it is re-mapped
        if var.sub != 0:
            return None if self.od[(var.index, 0)] == 0 else co.SdoAbortCode.WRONG_DEVICE_STATE
        if value > _MAX_MAPPED:
            return co.SdoAbortCode.VALUE_OUT_OF_RANGE
        mapped = [
            self._mapped_var(self.od[(var.index, i)], rx=var.index == 0x1600) for i in range(1, value + 1)
        ]
        if any(m is None for m in mapped) or sum(m.size for m in mapped if m) > 8:
            return co.SdoAbortCode.CANNOT_MAP
        return None

    def _mapped_var(self, entry: int, *, rx: bool) -> co.Var | None:
        key = (entry >> 16, (entry >> 8) & 0xFF)
        var = self._vars.get(key)
        if (
            var is None
            or var.size * 8 != entry & 0xFF
            or var.index < 0x6000
            or (rx and key not in self._writable)
        ):
            return None
        return var

    # -- PDOs -----------------------------------------------------------------------------------------------

    def _mapping(self, index: int) -> list[co.Var]:
        entries = [self.od[(index, i)] for i in range(1, self.od[(index, 0)] + 1)]
        return [v for v in (self._mapped_var(e, rx=index == 0x1600) for e in entries) if v is not None]

    def _write_mapped(self, index: int, data: bytes) -> None:
        variables = self._mapping(index)
        if sum(var.size for var in variables) > len(data):
            return  # a short PDO is ignored
        offset = 0
        for var in variables:
            self._write(var, var.decode(data[offset : offset + var.size]), apply=False)
            offset += var.size
        if any(var.key == ds.CONTROLWORD.key for var in variables):
            # after the whole PDO: a new set-point bit refers to the target that came with it
            self._apply_controlword(self.od[ds.CONTROLWORD.key])

    def _on_sync(self) -> list[can.Message]:
        cob_id = self.od[co.TPDO1_COB_ID.key]
        if cob_id & co.PDO_DISABLED or self.od[co.TPDO1_TRANSMISSION.key] != co.TRANSMISSION_SYNC:
            return []
        self.od[ds.STATUSWORD.key] = self.statusword()
        payload = b"".join(var.encode(self.od[var.key]) for var in self._mapping(0x1A00))
        return [co.frame(cob_id, payload)] if payload else []

    # -- the drive ------------------------------------------------------------------------------------------

    def _apply_controlword(self, controlword: int) -> None:
        previous = self._previous_cw
        self._previous_cw = controlword
        before = self.state
        after = ds.next_state(before, controlword, previous)
        if before is State.FAULT and after is not State.FAULT and self._persistent_fault:
            after = State.FAULT  # the cause is still there: the reset does not take
        self.state = after
        if before is State.FAULT and after is not State.FAULT:
            self.od[ds.ERROR_CODE.key] = 0
            self.od[co.ERROR_REGISTER.key] = 0
            self._pending_emcy_reset = True
        if after is State.OPERATION_ENABLED and before is not State.OPERATION_ENABLED:
            self._setpoint = self.position  # never jump to a stale target on enable
        if self.od[ds.MODES_OF_OPERATION.key] == Mode.PROFILE_POSITION:
            new_setpoint = controlword & ds.CW_NEW_SETPOINT
            if new_setpoint and not previous & ds.CW_NEW_SETPOINT and after is State.OPERATION_ENABLED:
                self._setpoint = float(self.od[ds.TARGET_POSITION.key])
                self._setpoint_ack = True
            elif not new_setpoint:
                self._setpoint_ack = False

    def take_emcy_reset(self) -> list[can.Message]:
        if self._pending_emcy_reset:
            self._pending_emcy_reset = False
            return [co.emcy(self.node_id, 0, 0)]
        return []

    def _move(self, dt: float) -> None:
        mode = self.od[ds.MODES_OF_OPERATION.key]
        halted = bool(self.od[ds.CONTROLWORD.key] & ds.CW_HALT)
        if self.state in (State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE):
            self.velocity = _ramp(self.velocity, 0.0, self.od[ds.QUICK_STOP_DECELERATION.key] * dt)
            self._setpoint = self.position
        elif self.state is not State.OPERATION_ENABLED or not self.connected:
            self.velocity = 0.0
        elif mode == Mode.PROFILE_VELOCITY:
            target = 0.0 if halted else float(self.od[ds.TARGET_VELOCITY.key])
            speeding_up = abs(target) > abs(self.velocity) and target * self.velocity >= 0
            rate = self.od[ds.PROFILE_ACCELERATION.key if speeding_up else ds.PROFILE_DECELERATION.key]
            self.velocity = _ramp(self.velocity, target, rate * dt)
        elif mode == Mode.PROFILE_POSITION and not halted:
            step = self.od[ds.PROFILE_VELOCITY.key] * dt
            new = _ramp(self.position, self._setpoint, step)
            self.velocity = (new - self.position) / dt if dt > 0 else 0.0
            self.position = new
            return
        else:
            self.velocity = 0.0
        if mode == Mode.PROFILE_VELOCITY:
            self.position += self.velocity / 60.0 * dt * 4096  # a 4096-count encoder on the motor shaft

    def statusword(self) -> int:
        word = ds.encode_state(self.state) | ds.SW_REMOTE
        if self.state not in (State.NOT_READY_TO_SWITCH_ON, State.SWITCH_ON_DISABLED):
            word |= ds.SW_VOLTAGE_ENABLED
        if self.od[ds.MODES_OF_OPERATION.key] == Mode.PROFILE_POSITION:
            if abs(self.position - self._setpoint) < 0.5:
                word |= ds.SW_TARGET_REACHED
            if self._setpoint_ack:
                word |= ds.SW_SETPOINT_ACKNOWLEDGE
        elif abs(self.velocity - self.od[ds.TARGET_VELOCITY.key]) < 0.5:
            word |= ds.SW_TARGET_REACHED
        self.od[ds.POSITION_ACTUAL.key] = round(self.position)
        self.od[ds.VELOCITY_ACTUAL.key] = round(self.velocity)
        return word

    def snapshot(self) -> DriveSnapshot:
        return DriveSnapshot(
            node_id=self.node_id,
            nmt=self.nmt,
            state=self.state,
            mode=self.od[ds.MODES_OF_OPERATION.key],
            controlword=self.od[ds.CONTROLWORD.key],
            target_velocity=self.od[ds.TARGET_VELOCITY.key],
            target_position=self.od[ds.TARGET_POSITION.key],
            velocity=self.velocity,
            position=self.position,
            error_code=self.od[ds.ERROR_CODE.key],
            handshake_trips=self.handshake_trips,
        )


_SDO_STATES = (co.NmtState.PRE_OPERATIONAL, co.NmtState.OPERATIONAL)


def _ramp(value: float, target: float, max_step: float) -> float:
    if abs(target - value) <= max_step:
        return target
    return value + max_step if target > value else value - max_step


class DriveEmulator:
    """Several :class:`EmulatedDrive` nodes on one python-can bus, run by a background thread."""

    def __init__(
        self,
        channel: str = "mowfleet",
        *,
        interface: str = "virtual",
        node_ids: Iterable[int] = range(1, 10),
        positions: dict[int, int] | None = None,
        tick_s: float = 0.002,
    ) -> None:
        self.channel, self.interface, self.tick_s = channel, interface, tick_s
        positions = positions or {}
        self._drives = {n: EmulatedDrive(n, position=positions.get(n, 0)) for n in node_ids}
        self._lock = threading.Lock()
        self._bus: can.BusABC | None = None
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self.syncs = 0

    @classmethod
    def for_config(
        cls,
        channel: str,
        config: MotorConfig,
        *,
        deck_height_cm: float | None = None,
        interface: str = "virtual",
    ) -> DriveEmulator:
        """The drives of ``config``, the deck resting at ``deck_height_cm`` (default: fully raised)."""
        height = config.deck_max_cm if deck_height_cm is None else deck_height_cm
        positions = {d.node_id: config.deck_to_counts(height) for d in config.by_role(Role.DECK_LIFT)}
        return cls(
            channel, interface=interface, node_ids=[d.node_id for d in config.drives], positions=positions
        )

    def __enter__(self) -> DriveEmulator:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        self._bus = open_bus(self.interface, self.channel)
        now = time.monotonic()
        with self._lock:
            boot = [m for d in self._drives.values() for m in d.boot(now)]
        self._send(boot)
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="drive-emulator", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._bus is not None:
            self._bus.shutdown()
        self._bus = self._thread = None

    # -- test hooks -----------------------------------------------------------------------------------------

    def drive(self, node_id: int) -> DriveSnapshot:
        with self._lock:
            return copy.copy(self._drives[node_id].snapshot())

    def inject_fault(
        self, node_id: int, error_code: int = EMCY_OVERCURRENT, *, persistent: bool = False
    ) -> None:
        with self._lock:
            out = self._drives[node_id].inject_fault(error_code, persistent=persistent)
        self._send(out)

    def clear_fault_cause(self, node_id: int) -> None:
        with self._lock:
            self._drives[node_id].clear_fault_cause()

    def set_connected(self, node_id: int, connected: bool) -> None:
        """Cut (or restore) a drive's connection to the bus: it neither sends nor hears anything."""
        with self._lock:
            self._drives[node_id].connected = connected

    # -- the thread -----------------------------------------------------------------------------------------

    def _run(self) -> None:
        assert self._bus is not None
        last = time.monotonic()
        while self._running.is_set():
            msg = self._bus.recv(timeout=self.tick_s)
            now = time.monotonic()
            out: list[can.Message] = []
            with self._lock:
                if msg is not None:
                    if msg.arbitration_id == co.SYNC_ID:
                        self.syncs += 1
                    for drive in self._drives.values():
                        out += drive.handle(msg, now)
                        out += drive.take_emcy_reset()
                if now - last >= self.tick_s:
                    for drive in self._drives.values():
                        out += drive.tick(now, now - last)
                    last = now
            self._send(out)

    def _send(self, messages: list[can.Message]) -> None:
        if self._bus is None:
            return
        for msg in messages:
            with contextlib.suppress(
                can.CanError
            ):  # a full bus drops frames, as a real one loses arbitration
                self._bus.send(msg)
