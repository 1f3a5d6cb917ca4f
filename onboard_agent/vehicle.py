"""The vehicle port: what the agent's loop senses and drives, the same for the simulated and the real mower.

The tick never asks which one it has. Each control period it calls :meth:`Vehicle.sense` (time moves on by
``dt`` with the drives' last setpoints in force; back come the NMEA bytes the receiver sent meanwhile) and
:meth:`Vehicle.radar` (the nearest obstacle in the corridor of travel, and when the radars last saw).

- :class:`SimVehicle`: a :class:`~onboard_agent.sim.world.SimWorld` (bicycle model, GNSS simulator, a radar
  that always answers with the obstacle a test placed), or a radar driver on CAN if one is given.
- :class:`RealVehicle`: NMEA from a serial port or TCP, the ARS408 radars on CAN
  (:class:`~onboard_agent.radar.driver.RadarDriver`); the drives are the agent's ``MotorInterface``.
"""

from __future__ import annotations

import logging
import math
import threading
from typing import Any, Protocol

from onboard_agent.motors import MotorInterface
from protocol.geo import LocalFrame

log = logging.getLogger("mower.vehicle")


class Vehicle(Protocol):
    radar_source: str
    """``ars408`` (radars on CAN), ``sim`` (the simulated world's), or ``missing`` (none: the mower halts)."""

    def start(self, motors: MotorInterface) -> None: ...

    def close(self) -> None: ...

    def sense(self, dt: float, motors: MotorInterface) -> bytes: ...

    def radar(self, t: float, direction: int) -> tuple[float | None, float | None]: ...

    def bring_to(self, frame: LocalFrame, x: float, y: float, yaw: float) -> None: ...

    def saved_pose(self) -> dict[str, float] | None: ...

    def restore_pose(self, pose: dict[str, float], frame: LocalFrame | None) -> None: ...

    def position_wgs84(self) -> tuple[float, float] | None: ...


def _driver_reading(driver: Any, t: float, direction: int) -> tuple[float | None, float | None]:
    age = driver.last_scan_age()
    return driver.nearest(direction), (t - age if math.isfinite(age) else None)


class SimVehicle:
    """The simulated mower: the world moves on with the drives' setpoints and answers with NMEA."""

    def __init__(self, world: Any, radar_driver: Any = None) -> None:
        self.world = world
        self.radar_driver = radar_driver
        self.radar_source = "ars408" if radar_driver is not None else "sim"

    def start(self, motors: MotorInterface) -> None:
        motors.start()  # the simulated drives come up at once

    def close(self) -> None:
        return None

    def sense(self, dt: float, motors: MotorInterface) -> bytes:
        status = motors.status()
        rear = (status.wheel_speeds_mps[2] + status.wheel_speeds_mps[3]) / 2.0
        return self.world.advance(dt, status.steering_rad, rear)

    def radar(self, t: float, direction: int) -> tuple[float | None, float | None]:
        if self.radar_driver is not None:
            return _driver_reading(self.radar_driver, t, direction)
        return self.world.obstacle_distance(), t  # the simulated radar always answers

    def bring_to(self, frame: LocalFrame, x: float, y: float, yaw: float) -> None:
        """The mower is brought to a pose (the start of a plan)."""
        self.world.place(frame, x, y, yaw)

    def saved_pose(self) -> dict[str, float] | None:
        lon, lat = self.world.position_wgs84()
        return {"lon": lon, "lat": lat, "yaw": self.world.vehicle.yaw}

    def restore_pose(self, pose: dict[str, float], frame: LocalFrame | None) -> None:
        frame = frame or self.world.frame
        x, y = frame.to_local(pose["lon"], pose["lat"])
        self.world.place(frame, x, y, pose["yaw"])

    def position_wgs84(self) -> tuple[float, float] | None:
        return self.world.position_wgs84()


class RealVehicle:
    """The real mower: its receiver's NMEA stream and its radars; it stays where it is.

    A serial port or TCP socket blocks until bytes arrive (up to its timeout, 0.2 s): read in the control
    loop, it would stall the loop between two fixes and halt the mower on ``loop_overrun``. A reader thread
    collects what arrives; :meth:`sense` takes what came since the last period, without waiting.
    """

    def __init__(self, nmea_source: Any = None, radar_driver: Any = None) -> None:
        self.nmea_source = nmea_source
        self.radar_driver = radar_driver
        self.radar_source = "ars408" if radar_driver is not None else "missing"
        self._buffer = bytearray()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None

    def start(self, motors: MotorInterface) -> None:
        # the real drives were brought up before (a failed bring-up names each drive)
        if self.nmea_source is not None and self._reader is None:
            self._reader = threading.Thread(target=self._read, name="nmea-reader", daemon=True)
            self._reader.start()

    def close(self) -> None:
        self._stop.set()
        if self._reader is not None:
            self._reader.join(timeout=1.0)

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.nmea_source.read()
            except (OSError, ValueError) as exc:  # the stream closed: no more fixes, the mower halts
                log.error("GNSS source failed: %s", exc)
                return
            if data:
                with self._lock:
                    self._buffer += data

    def sense(self, dt: float, motors: MotorInterface) -> bytes:
        with self._lock:
            data, self._buffer = bytes(self._buffer), bytearray()
        return data

    def radar(self, t: float, direction: int) -> tuple[float | None, float | None]:
        if self.radar_driver is None:
            return None, None
        return _driver_reading(self.radar_driver, t, direction)

    def bring_to(self, frame: LocalFrame, x: float, y: float, yaw: float) -> None:
        return None  # a real mower is driven to the start by its operator

    def saved_pose(self) -> dict[str, float] | None:
        return None  # its receiver says where it is

    def restore_pose(self, pose: dict[str, float], frame: LocalFrame | None) -> None:
        return None

    def position_wgs84(self) -> tuple[float, float] | None:
        return None
