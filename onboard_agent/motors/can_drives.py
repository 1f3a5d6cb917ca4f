"""The nine CiA 402 drives of the mower over CAN (python-can), as a ``MotorInterface``.

Bring-up (:meth:`CanDrives.start`): NMT reset communication and wait for every drive's boot-up; check each is
a CiA 402 device; configure it by SDO (mode of operation 0x6060, ramps, quick stop and connection-loss
behaviour, its heartbeat and the consumer heartbeat that watches the controller, then the PDO mapping);
NMT start; walk each drive's state machine to OPERATION_ENABLED with controlwords sent by PDO, reading the
statusword back. Position drives start with their target at their actual position, so nothing moves at
bring-up.

Each control cycle (:meth:`CanDrives.heartbeat`): one RPDO per drive (controlword 0x6040 and target, 0x60FF
target velocity for traction or 0x607A target position for the others), then SYNC, to which each drive
answers with its TPDO (statusword 0x6041 and 0x606C velocity actual or 0x6064 position actual), then the
controller's heartbeat. The drives quick-stop by themselves if that heartbeat stops for longer than
``MotorConfig.handshake_timeout_ms`` (the seed paper's handshake, section II.3), and CanDrives reports a
drive whose own heartbeat stops.

Why hand-written and not the ``canopen`` package: the agent needs seven CiA 301 services (NMT, SYNC,
heartbeat, EMCY, expedited SDO, one RPDO, one TPDO) and five CiA 402 objects, about 150 readable lines in
:mod:`~onboard_agent.motors.canopen` and :mod:`~onboard_agent.motors.cia402`, which the drive emulator shares,
so both sides of every test speak the same, small, inspectable protocol. ``canopen`` would add EDS files,
its own network thread and SDO machinery we do not use, and would still leave the CiA 402 state handling,
the handshake and the emulator to write.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import can

from onboard_agent.canbus import open_bus, parse_channel
from onboard_agent.motors import canopen as co
from onboard_agent.motors import cia402 as ds
from onboard_agent.motors.cia402 import Mode, State
from onboard_agent.motors.config import DriveSpec, MotorConfig, Role
from onboard_agent.motors.interface import (
    DriveStatus,
    MotorError,
    MotorStatus,
    checked_deck_height,
    checked_steering,
    checked_wheel_speeds,
)
from onboard_agent.watchdog import Watchdog

_log = logging.getLogger(__name__)

HEARTBEAT_LOST_PERIODS = 3
"""A drive silent for this many of its heartbeat periods is reported offline."""


@dataclass
class _Drive:
    spec: DriveSpec
    heartbeat: Watchdog
    sdo: queue.Queue[co.SdoFrame] = field(default_factory=queue.Queue)
    booted: bool = False
    statusword: int | None = None
    actual: int = 0
    target: int = 0
    halt: bool = False
    fault_reset: bool = False
    error_code: int = 0
    tripped: str | None = None
    """A quick stop the drive took by itself (the handshake): held until ``reset_faults``."""
    recovering: bool = False
    """``reset_faults`` was called and the drive has not reported OPERATION_ENABLED since: a statusword
    still showing the old quick stop is not a new trip."""
    setpoint_pending: bool = False
    setpoint_sent: int | None = None

    @property
    def state(self) -> State:
        return State.NOT_READY_TO_SWITCH_ON if self.statusword is None else ds.decode_state(self.statusword)

    @property
    def label(self) -> str:
        return f"{self.spec.name} (node {self.spec.node_id})"


class CanDrives:
    """The mower's drives on a CAN bus. Thread-safe: the bus is read by a python-can ``Notifier`` thread."""

    def __init__(
        self,
        channel: str = "virtual:mowfleet",
        config: MotorConfig | None = None,
        *,
        bus: can.BusABC | None = None,
        bitrate: int | None = None,
        sdo_timeout_s: float = 0.5,
        bringup_timeout_s: float = 3.0,
        cycle_s: float = 0.02,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.config = config or MotorConfig()
        self.channel = channel
        self._bus = bus
        self._own_bus = bus is None
        self._bitrate = bitrate
        self._sdo_timeout_s = sdo_timeout_s
        self._bringup_timeout_s = bringup_timeout_s
        self._cycle_s = cycle_s
        self._clock = clock
        self._lock = threading.Lock()
        lost_after = HEARTBEAT_LOST_PERIODS * self.config.drive_heartbeat_ms / 1000.0
        self._drives = {d.node_id: _Drive(d, Watchdog(lost_after)) for d in self.config.drives}
        self._traction = [self._drives[d.node_id] for d in self.config.by_role(Role.TRACTION)]
        self._notifier: can.Notifier | None = None
        self._started = False
        self._bringing_up = False
        self._quick_stop = False

    # -- bring-up -----------------------------------------------------------------------------------------

    def start(self, *, reset_faults: bool = False) -> None:
        """Bring the drives up; raises :class:`MotorError` naming each drive that did not come up.

        A drive found in FAULT fails the bring-up, unless ``reset_faults`` (the operator has seen it).
        """
        if self._started:
            return
        if self._bus is None:
            interface, channel = parse_channel(self.channel)
            kwargs = {} if self._bitrate is None else {"bitrate": self._bitrate}
            self._bus = open_bus(interface, channel, **kwargs)
        self._notifier = can.Notifier(self._bus, [self._on_message])
        self._bringing_up = True
        try:
            self._bring_up(reset_faults)
        except BaseException:
            self.close()
            raise
        finally:
            self._bringing_up = False
        self._started = True

    def _bring_up(self, reset_faults: bool) -> None:
        self._send([co.nmt(co.NmtCommand.RESET_COMMUNICATION)])
        self._wait_until(
            lambda: all(d.booted for d in self._drives.values()),
            lambda: (
                "drives did not boot: " + ", ".join(d.label for d in self._drives.values() if not d.booted)
            ),
        )
        for drive in self._drives.values():
            self._configure(drive)
        self._send([co.nmt(co.NmtCommand.START)])

        def not_enabled(drives: list[_Drive]) -> str:
            return "drives not enabled: " + ", ".join(
                f"{d.label} {d.state.value}"
                + (f" ({ds.describe_emcy(d.error_code)})" if d.error_code else "")
                for d in drives
            )

        deadline = self._clock() + self._bringup_timeout_s
        resets_left = 1 if reset_faults else 0
        while True:
            self._cycle()
            time.sleep(self._cycle_s)
            with self._lock:
                if all(d.state is State.OPERATION_ENABLED for d in self._drives.values()):
                    return
                failed = [d for d in self._drives.values() if d.state is State.FAULT]
                if failed and resets_left:
                    resets_left -= 1
                    for d in failed:
                        d.fault_reset = True
                    failed = []
                late = [d for d in self._drives.values() if d.state is not State.OPERATION_ENABLED]
            if failed or self._clock() > deadline:
                raise MotorError(not_enabled(failed or late))

    def _configure(self, d: _Drive) -> None:
        cfg = self.config
        device_type = self._read(d, co.DEVICE_TYPE)
        if device_type & 0xFFFF != ds.DEVICE_PROFILE_402:
            raise MotorError(f"{d.label} is not a CiA 402 drive (device type 0x{device_type:08X})")
        error_code = self._read(d, ds.ERROR_CODE)
        with self._lock:
            d.error_code = error_code
        velocity = d.spec.mode is Mode.PROFILE_VELOCITY
        self._write(d, ds.MODES_OF_OPERATION, d.spec.mode)
        self._write(d, ds.QUICK_STOP_OPTION, ds.QUICK_STOP_STAY)
        self._write(d, ds.ABORT_CONNECTION_OPTION, ds.ABORT_CONNECTION_QUICK_STOP)
        if velocity:
            self._write(d, ds.PROFILE_ACCELERATION, cfg.traction_acceleration_rpm_s)
            self._write(d, ds.PROFILE_DECELERATION, cfg.traction_deceleration_rpm_s)
            self._write(d, ds.QUICK_STOP_DECELERATION, cfg.traction_quick_stop_rpm_s)
        else:
            speed = {
                Role.STEERING: cfg.steering_speed_counts_s,
                Role.DECK_LIFT: cfg.deck_speed_counts_s,
                Role.BLADE_CLUTCH: cfg.blade_speed_counts_s,
            }[d.spec.role]
            self._write(d, ds.PROFILE_VELOCITY, speed)
        self._write(d, co.PRODUCER_HEARTBEAT_MS, cfg.drive_heartbeat_ms)
        self._write(d, co.CONSUMER_HEARTBEAT, (cfg.controller_node_id << 16) | cfg.handshake_timeout_ms)
        target = ds.TARGET_VELOCITY if velocity else ds.TARGET_POSITION
        actual = ds.VELOCITY_ACTUAL if velocity else ds.POSITION_ACTUAL
        n = d.spec.node_id
        self._map_pdo(d, co.RPDO1_COB_ID, co.RPDO1_MAPPING, co.RPDO1_TRANSMISSION, co.TRANSMISSION_ASYNC,
                      co.RPDO1_BASE + n, [ds.CONTROLWORD, target])  # fmt: skip
        self._map_pdo(d, co.TPDO1_COB_ID, co.TPDO1_MAPPING, co.TPDO1_TRANSMISSION, co.TRANSMISSION_SYNC,
                      co.TPDO1_BASE + n, [ds.STATUSWORD, actual])  # fmt: skip
        position = self._read(d, ds.POSITION_ACTUAL)
        with self._lock:
            d.actual = 0 if velocity else position
            d.target = 0 if velocity else position

    def _map_pdo(
        self,
        d: _Drive,
        cob: co.Var,
        mapping: co.Var,
        transmission: co.Var,
        transmission_type: int,
        cob_id: int,
        variables: Sequence[co.Var],
    ) -> None:
        self._write(d, cob, cob_id | co.PDO_DISABLED)
        self._write(d, mapping, 0)
        for i, var in enumerate(variables, start=1):
            self._write(d, co.Var(mapping.index, i, "I"), var.mapping())
        self._write(d, mapping, len(variables))
        self._write(d, transmission, transmission_type)
        self._write(d, cob, cob_id)

    # -- SDO client ---------------------------------------------------------------------------------------

    def _transfer(self, d: _Drive, request: can.Message, var: co.Var, verb: str) -> co.SdoFrame:
        while not d.sdo.empty():
            d.sdo.get_nowait()
        self._send([request])
        try:
            reply = d.sdo.get(timeout=self._sdo_timeout_s)
        except queue.Empty:
            raise MotorError(f"{d.label}: no SDO answer {verb} {var}") from None
        if reply.kind == "abort":
            raise MotorError(f"{d.label}: {verb} {var} refused: {co.describe_abort(reply.abort_code)}")
        if (reply.index, reply.sub) != var.key:
            raise MotorError(f"{d.label}: SDO answer for 0x{reply.index:04X}:{reply.sub:02X}, expected {var}")
        return reply

    def _write(self, d: _Drive, var: co.Var, value: int) -> None:
        reply = self._transfer(d, co.sdo_download(d.spec.node_id, var, value), var, "writing")
        if reply.kind != "download_ok":
            raise MotorError(f"{d.label}: unexpected SDO answer writing {var}: {reply.kind}")

    def _read(self, d: _Drive, var: co.Var) -> int:
        reply = self._transfer(d, co.sdo_upload(d.spec.node_id, var), var, "reading")
        if reply.kind != "upload_ok":
            raise MotorError(f"{d.label}: unexpected SDO answer reading {var}: {reply.kind}")
        return var.decode(reply.data.ljust(var.size, b"\x00"))

    # -- receiving ----------------------------------------------------------------------------------------

    def _on_message(self, msg: can.Message) -> None:
        """The Notifier thread's listener; a frame it cannot read is logged, never fatal to the thread."""
        try:
            self._receive(msg)
        except Exception:
            _log.exception("cannot process CAN frame %s", msg)

    def _receive(self, msg: can.Message) -> None:
        if msg.is_extended_id or msg.is_error_frame:
            return
        function, node_id = msg.arbitration_id & 0x780, msg.arbitration_id & 0x7F
        d = self._drives.get(node_id)
        if d is None:
            return
        data = bytes(msg.data)
        now = self._clock()
        with self._lock:
            if function == co.TPDO1_BASE and len(data) >= 6:
                self._on_tpdo(d, data)
            elif function == co.HEARTBEAT_BASE and data:
                d.heartbeat.kick(now)
                if data[0] == co.NmtState.BOOT_UP:
                    d.booted = True
            elif function == co.EMCY_BASE and len(data) >= 3:
                code, _ = co.parse_emcy(data)
                d.error_code = code
                if code == co.EMCY_HEARTBEAT_ERROR:
                    self._note_trip(d, ds.describe_emcy(code))
            elif function == co.SDO_RESPONSE_BASE:
                d.sdo.put(co.parse_sdo(data, from_server=True))

    def _on_tpdo(self, d: _Drive, data: bytes) -> None:
        d.statusword = ds.STATUSWORD.decode(data[0:2])
        d.actual = ds.VELOCITY_ACTUAL.decode(data[2:6])
        state = d.state
        if state is State.QUICK_STOP_ACTIVE:
            self._note_trip(d, "quick stop by the drive")
        if state is State.OPERATION_ENABLED:
            d.error_code = 0  # (the drive also sends EMCY 0000 on a fault reset)
            d.recovering = False
        acknowledged = d.statusword & ds.SW_SETPOINT_ACKNOWLEDGE
        if acknowledged and d.setpoint_sent == d.target:
            d.setpoint_pending = False

    def _note_trip(self, d: _Drive, why: str) -> None:
        """Latch a stop the drive took by itself, unless it is explained: a quick stop we asked for, the
        bring-up (whose own pauses may trip the handshake), or the echo of a state just reset."""
        if not (self._quick_stop or self._bringing_up or d.recovering) and d.tripped is None:
            d.tripped = why

    # -- commands -----------------------------------------------------------------------------------------

    def set_wheel_speeds(self, speeds_mps: Sequence[float]) -> None:
        speeds = checked_wheel_speeds(speeds_mps, self.config)
        self._require_started()
        with self._lock:
            for d, v in zip(self._traction, speeds, strict=True):
                d.target = round(self.config.mps_to_rpm(v))
                d.halt = False

    def set_steering_angle(self, angle_rad: float) -> None:
        counts = self.config.steering_to_counts(checked_steering(angle_rad, self.config))
        self._set_positions(Role.STEERING, counts)

    def set_deck_height(self, height_cm: float) -> None:
        counts = self.config.deck_to_counts(checked_deck_height(height_cm, self.config))
        self._set_positions(Role.DECK_LIFT, counts)

    def set_blade(self, on: bool) -> None:
        self._set_positions(Role.BLADE_CLUTCH, self.config.blade_engaged_counts if on else 0)

    def stop(self) -> None:
        self._require_started()
        with self._lock:
            for d in self._traction:
                d.target, d.halt = 0, True
        self.set_blade(False)
        self._send(self._setpoint_frames())

    def quick_stop(self) -> None:
        self._require_started()
        with self._lock:
            self._quick_stop = True
            for d in self._traction:
                d.target = 0
        self._set_positions(Role.BLADE_CLUTCH, 0)
        self._send(self._setpoint_frames())

    def reset_faults(self) -> None:
        self._require_started()
        with self._lock:
            self._quick_stop = False
            for d in self._drives.values():
                d.fault_reset = d.state is State.FAULT
                d.tripped = None
                d.recovering = True
                if d.spec.role is Role.TRACTION:
                    d.target, d.halt = 0, False
                elif d.spec.role is Role.BLADE_CLUTCH:
                    d.target, d.setpoint_pending = 0, True
                else:
                    d.target, d.setpoint_pending = d.actual, False  # hold where it stands

    def heartbeat(self, now: float | None = None) -> None:
        """Send the set-points, SYNC and the controller's heartbeat. ``now`` is not needed on a real bus."""
        self._require_started()
        self._cycle()

    def _cycle(self) -> None:
        frames = self._setpoint_frames()
        frames.append(co.sync())
        frames.append(co.heartbeat(self.config.controller_node_id, co.NmtState.OPERATIONAL))
        self._send(frames)

    def _set_positions(self, role: Role, counts: int) -> None:
        self._require_started()
        with self._lock:
            for d in self._drives.values():
                if d.spec.role is role and d.target != counts:
                    d.target, d.setpoint_pending = counts, True

    def _setpoint_frames(self) -> list[can.Message]:
        with self._lock:
            frames = []
            for d in self._drives.values():
                cw = self._controlword(d)
                payload = ds.CONTROLWORD.encode(cw) + ds.TARGET_VELOCITY.encode(d.target)
                frames.append(co.frame(co.RPDO1_BASE + d.spec.node_id, payload))
            return frames

    def _controlword(self, d: _Drive) -> int:
        stopping = self._quick_stop or d.tripped is not None
        target = State.QUICK_STOP_ACTIVE if stopping else State.OPERATION_ENABLED
        cw = ds.controlword_towards(d.state, target, fault_reset=d.fault_reset)
        if cw == ds.Command.FAULT_RESET:
            d.fault_reset = False  # a single rising edge of bit 7; reset_faults() again for another
        if cw != ds.Command.ENABLE_OPERATION:
            return cw
        if d.spec.mode is Mode.PROFILE_VELOCITY:
            return cw | (ds.CW_HALT if d.halt else 0)
        cw |= ds.CW_CHANGE_SET_IMMEDIATELY
        acknowledged = d.statusword is not None and d.statusword & ds.SW_SETPOINT_ACKNOWLEDGE
        if d.setpoint_pending and not acknowledged:
            d.setpoint_sent = d.target
            cw |= ds.CW_NEW_SETPOINT
        return cw

    # -- status -------------------------------------------------------------------------------------------

    def status(self) -> MotorStatus:
        now = self._clock()
        cfg = self.config
        with self._lock:
            drives = tuple(self._drive_status(d, now) for d in self._drives.values())
        by_role = {role: [s for s in drives if s.role is role] for role in Role}
        wheels = tuple(s.actual for s in by_role[Role.TRACTION])
        deck = by_role[Role.DECK_LIFT]
        clutch = by_role[Role.BLADE_CLUTCH]
        steering = by_role[Role.STEERING]
        faults = tuple(f"{s.name} (node {s.node_id}): {s.fault}" for s in drives if s.fault)
        return MotorStatus(
            wheel_speeds_mps=(wheels[0], wheels[1], wheels[2], wheels[3]),
            steering_rad=steering[0].actual if steering else 0.0,
            deck_height_cm=sum(s.actual for s in deck) / len(deck) if deck else cfg.deck_min_cm,
            blade_on=bool(clutch) and all(s.actual > 0.5 for s in clutch),
            ready=self._started
            and not self._quick_stop
            and all(s.online and s.state is State.OPERATION_ENABLED and not s.fault for s in drives),
            faults=faults,
            drives=drives,
        )

    def _drive_status(self, d: _Drive, now: float) -> DriveStatus:
        online = d.heartbeat.armed and not d.heartbeat.expired(now)
        fault = None
        if not online:
            age = d.heartbeat.age(now)
            fault = "no heartbeat" + ("" if age == float("inf") else f" for {age:.1f} s")
        elif d.state is State.FAULT:
            fault = f"fault {ds.describe_emcy(d.error_code)}"
        elif d.tripped is not None:
            fault = f"quick-stopped ({d.tripped}); reset_faults() to re-enable"
        return DriveStatus(
            node_id=d.spec.node_id,
            name=d.spec.name,
            role=d.spec.role,
            state=d.state,
            online=online,
            target=self._to_vehicle_units(d.spec.role, d.target),
            actual=self._to_vehicle_units(d.spec.role, d.actual),
            fault=fault,
        )

    def _to_vehicle_units(self, role: Role, value: int) -> float:
        cfg = self.config
        if role is Role.TRACTION:
            return cfg.rpm_to_mps(value)
        if role is Role.STEERING:
            return cfg.counts_to_steering(value)
        if role is Role.DECK_LIFT:
            return cfg.counts_to_deck(value)
        return value / cfg.blade_engaged_counts if cfg.blade_engaged_counts else 0.0

    # -- plumbing -----------------------------------------------------------------------------------------

    def close(self) -> None:
        """Quick-stop the drives and leave the bus; the drives then also see the handshake go silent."""
        if self._started and self._bus is not None:
            with contextlib.suppress(can.CanError):
                self.quick_stop()
        self._started = False
        if self._notifier is not None:
            self._notifier.stop()
            self._notifier = None
        if self._own_bus and self._bus is not None:
            self._bus.shutdown()
            self._bus = None

    def __enter__(self) -> CanDrives:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _require_started(self) -> None:
        if not self._started and self._notifier is None:
            raise MotorError("drives not started: call start() first")

    def _send(self, frames: Sequence[can.Message]) -> None:
        assert self._bus is not None
        for msg in frames:
            self._bus.send(msg)

    def _wait_until(self, done: Callable[[], bool], why: Callable[[], str]) -> None:
        deadline = self._clock() + self._bringup_timeout_s
        while True:
            with self._lock:
                if done():
                    return
                if self._clock() > deadline:
                    raise MotorError(why())
            time.sleep(0.005)
