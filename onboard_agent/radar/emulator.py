"""An emulator of ARS408 radars on a python-can bus, to test :class:`RadarDriver` without hardware.

Each emulated sensor sends, every ``cycle_s`` (70 ms, the ARS408's own cycle), its object list: an
``Obj_0_Status`` with the number of objects, then one ``Obj_1_General`` each, at the IDs of its sensor ID.
Tests place objects in the sensor's frame (:meth:`RadarEmulator.set_objects`), or silence a sensor
(:meth:`RadarEmulator.silence`) to make it stale. ``interface="virtual"`` buses with the same channel name
see each other's frames in one process.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Sequence

import can

from onboard_agent.canbus import open_bus
from onboard_agent.radar import ars408


class RadarEmulator:
    def __init__(
        self,
        channel: str = "mowfleet-radar",
        *,
        interface: str = "virtual",
        sensor_ids: Sequence[int] = (0, 1),
        cycle_s: float = 0.07,
    ) -> None:
        self.channel, self.interface, self.cycle_s = channel, interface, cycle_s
        self._objects: dict[int, tuple[ars408.Detection, ...]] = {i: () for i in sensor_ids}
        self._silent: set[int] = set()
        self._counter = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._bus: can.BusABC | None = None
        self._thread: threading.Thread | None = None

    def __enter__(self) -> RadarEmulator:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        self._bus = open_bus(self.interface, self.channel)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="radar-emulator", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._bus is not None:
            self._bus.shutdown()
        self._bus = self._thread = None

    @property
    def sensor_ids(self) -> tuple[int, ...]:
        return tuple(self._objects)

    def set_objects(self, sensor_id: int, points: Iterable[tuple[float, float]]) -> None:
        """Objects the sensor sees from now on, ``(forward, left)`` metres in its own frame."""
        objs = tuple(ars408.Detection(i, x, y) for i, (x, y) in enumerate(points))
        with self._lock:
            self._objects[sensor_id] = objs

    def silence(self, sensor_id: int, silent: bool = True) -> None:
        with self._lock:
            (self._silent.add if silent else self._silent.discard)(sensor_id)

    def _frames(self) -> list[can.Message]:
        with self._lock:
            self._counter += 1
            lists = [(i, objs) for i, objs in self._objects.items() if i not in self._silent]
            counter = self._counter
        out = []
        for sensor_id, objs in lists:
            status, general = ars408.frame_ids(sensor_id)
            out.append(
                can.Message(
                    arbitration_id=status, data=ars408.encode_status(len(objs), counter), is_extended_id=False
                )
            )
            out += [
                can.Message(arbitration_id=general, data=ars408.encode_general(o), is_extended_id=False)
                for o in objs
            ]
        return out

    def _run(self) -> None:
        while not self._stop.wait(self.cycle_s):
            bus = self._bus
            if bus is None:
                return
            for msg in self._frames():
                try:
                    bus.send(msg)
                except can.CanError:
                    return
