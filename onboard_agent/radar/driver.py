"""The mower's radars: ARS408 object lists read with python-can, the nearest object in the driving corridor.

:class:`RadarDriver` reads one bus with a python-can ``Notifier`` thread. Each radar (:class:`RadarMount`:
its ARS408 sensor ID and where it sits on the vehicle, looking forward or back) delivers a *scan* when a
cycle is complete: its ``Obj_0_Status`` announced N objects and N ``Obj_1_General`` arrived. A cycle cut
short (the next status came first) is dropped, not half used.

What the safety supervisor gets, every control cycle:

- :meth:`RadarDriver.last_scan_age` -- the age of the *oldest* radar's latest scan (``inf`` while one has
  never delivered): one blind radar makes the mower blind, and the supervisor halts on ``radar_stale``.
- :meth:`RadarDriver.nearest` -- the distance from the body outline to the nearest object in the driving
  corridor, forward (ahead of the body's front) or in reverse (behind its rear): objects within the body's
  half width plus ``corridor_margin_m`` of its centre line, from any radar, transformed into the vehicle
  frame (x forward from the rear axle, y left).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import can

from onboard_agent.canbus import open_bus, parse_channel
from onboard_agent.radar import ars408

log = logging.getLogger("mower.radar")


@dataclass(frozen=True)
class RadarMount:
    """One radar on the vehicle: its sensor ID and its pose in the vehicle frame (yaw 0: looking forward)."""

    sensor_id: int = 0
    x_m: float = 2.2
    y_m: float = 0.0
    yaw_rad: float = 0.0


FRONT = RadarMount(0, 2.2, 0.0, 0.0)
REAR = RadarMount(1, -0.4, 0.0, math.pi)


@dataclass(frozen=True)
class Obstacle:
    """An object in the vehicle frame."""

    x_m: float
    y_m: float
    source: int  # sensor ID


@dataclass
class _Cycle:
    expected: int = -1
    objects: list[ars408.Detection] = field(default_factory=list)


@dataclass
class _Sensor:
    mount: RadarMount
    cycle: _Cycle = field(default_factory=_Cycle)
    scan: tuple[Obstacle, ...] = ()
    scan_time: float | None = None
    scans: int = 0


class RadarDriver:
    """ARS408 radars on one CAN bus (``"socketcan:can1"``, ``"virtual:radar"``...)."""

    def __init__(
        self,
        channel: str = "virtual:mowfleet-radar",
        mounts: Sequence[RadarMount] = (FRONT, REAR),
        *,
        body_front_m: float = 2.2,
        body_rear_m: float = 0.4,
        body_half_width_m: float = 1.2,
        corridor_margin_m: float = 0.3,
        bus: can.BusABC | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        ids = [m.sensor_id for m in mounts]
        if not mounts or len(set(ids)) != len(ids):
            raise ValueError(f"radars need distinct sensor IDs, got {ids}")
        self.channel = channel
        self.body_front_m, self.body_rear_m = body_front_m, body_rear_m
        self.corridor_half_width_m = body_half_width_m + corridor_margin_m
        self._clock = clock
        self._bus = bus
        self._own_bus = bus is None
        self._notifier: can.Notifier | None = None
        self._lock = threading.Lock()
        self._sensors: dict[int, _Sensor] = {}
        self._by_frame: dict[int, tuple[_Sensor, bool]] = {}
        for m in mounts:
            sensor = _Sensor(m)
            status, general = ars408.frame_ids(m.sensor_id)
            self._sensors[m.sensor_id] = sensor
            self._by_frame[status] = (sensor, True)
            self._by_frame[general] = (sensor, False)

    def start(self) -> None:
        if self._notifier is not None:
            return
        if self._bus is None:
            interface, channel = parse_channel(self.channel)
            self._bus = open_bus(interface, channel)
        self._notifier = can.Notifier(self._bus, [self._on_message])

    def close(self) -> None:
        if self._notifier is not None:
            self._notifier.stop()
            self._notifier = None
        if self._bus is not None and self._own_bus:
            self._bus.shutdown()
            self._bus = None

    def __enter__(self) -> RadarDriver:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading ------------------------------------------------------------------------------------------

    def _on_message(self, msg: can.Message) -> None:
        """The Notifier thread's listener; a frame it cannot read is logged, never fatal to the thread."""
        entry = self._by_frame.get(msg.arbitration_id)
        if entry is None or msg.is_error_frame or msg.is_remote_frame:
            return
        sensor, is_status = entry
        try:
            if is_status:
                n, _counter = ars408.decode_status(bytes(msg.data))
            else:
                detection = ars408.decode_general(bytes(msg.data))
        except Exception as exc:  # a malformed frame from the bus: drop the cycle, keep reading
            log.warning(
                "radar %d: unreadable frame 0x%03X: %s", sensor.mount.sensor_id, msg.arbitration_id, exc
            )
            with self._lock:
                sensor.cycle = _Cycle()
            return
        now = self._clock()
        with self._lock:
            if is_status:
                sensor.cycle = _Cycle(expected=n)
            elif sensor.cycle.expected >= 0:
                sensor.cycle.objects.append(detection)
            else:
                return  # an object before any status: the cycle's start was missed
            cycle = sensor.cycle
            if len(cycle.objects) == cycle.expected:
                sensor.scan = tuple(_to_vehicle(sensor.mount, d) for d in cycle.objects)
                sensor.scan_time = now
                sensor.scans += 1
                sensor.cycle = _Cycle()

    # -- what the supervisor asks -------------------------------------------------------------------------

    def last_scan_age(self) -> float:
        """Seconds since the oldest radar's latest complete scan; ``inf`` if one never delivered."""
        now = self._clock()
        with self._lock:
            times = [s.scan_time for s in self._sensors.values()]
        if any(t is None for t in times):
            return math.inf
        return max(now - t for t in times if t is not None)

    def obstacles(self) -> tuple[Obstacle, ...]:
        with self._lock:
            return tuple(o for s in self._sensors.values() for o in s.scan)

    def nearest(self, direction: int) -> float | None:
        """Distance from the body to the nearest object in the corridor of travel (``direction`` +1 forward,
        -1 reverse); ``None`` when the corridor is clear."""
        best: float | None = None
        for o in self.obstacles():
            if abs(o.y_m) > self.corridor_half_width_m:
                continue
            d = o.x_m - self.body_front_m if direction >= 0 else -self.body_rear_m - o.x_m
            if d < 0:
                continue  # beside the body, or on the other side of it
            best = d if best is None else min(best, d)
        return best

    def scans(self, sensor_id: int) -> int:
        with self._lock:
            return self._sensors[sensor_id].scans


def _to_vehicle(mount: RadarMount, d: ars408.Detection) -> Obstacle:
    c, s = math.cos(mount.yaw_rad), math.sin(mount.yaw_rad)
    x = mount.x_m + c * d.dist_long_m - s * d.dist_lat_m
    y = mount.y_m + s * d.dist_long_m + c * d.dist_lat_m
    return Obstacle(x, y, mount.sensor_id)
