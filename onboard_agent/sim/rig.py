"""A hardware rig: the real agent's hardware path, with every device emulated at its own interface.

- the drives: :class:`~onboard_agent.motors.emulator.DriveEmulator`, CiA 402 nodes on a python-can bus;
- the GNSS receiver: NMEA over TCP (a server the agent's ``tcp://`` source connects to), measured on
- the vehicle: :class:`~onboard_agent.sim.world.SimWorld`'s bicycle model, moved by what the emulated drives
  actually do (the rear wheels' motor speed, the steering drive's position), not by what the agent meant;
- the radars: :class:`~onboard_agent.radar.emulator.RadarEmulator`, ARS408 object lists on CAN.

The agent under test sees only CAN frames and NMEA bytes, as on the machine: ``CanDrives``, a
``TcpNmeaSource`` and a ``RadarDriver``. Runs on the wall clock (a thread steps the world every 25 ms).

The buses are python-can's in-process ``virtual`` ones (the agent in the same process), or, with a
``hub_port``, two channels of a :class:`~onboard_agent.sim.can_hub.CanHub` the rig serves on 127.0.0.1,
which an agent in another process opens with ``--can socketcand:CHANNEL@127.0.0.1:PORT``
(``mower-agent rig`` runs the rig as a process of its own, :mod:`onboard_agent.sim.rig_process`).
"""

from __future__ import annotations

import socket
import threading
import time

from onboard_agent.canbus import parse_channel
from onboard_agent.motors.config import MotorConfig, Role
from onboard_agent.motors.emulator import DriveEmulator
from onboard_agent.radar.emulator import RadarEmulator
from onboard_agent.sim.can_hub import CanHub
from onboard_agent.sim.world import PHYSICS_DT, SimWorld
from protocol.geo import LocalFrame


class HardwareRig:
    """The emulated devices; ``can`` and ``radar_can`` (channel strings) and ``gps`` are what the agent
    opens: its ``--can``, ``--radar`` and ``--gps``."""

    def __init__(
        self,
        frame: LocalFrame,
        *,
        can: str = "rig",
        radar_can: str = "rig-radar",
        seed: int = 0,
        hub_port: int | None = None,
        gps_port: int = 0,
    ) -> None:
        self.config = MotorConfig()
        self.hub = None if hub_port is None else CanHub("127.0.0.1", hub_port)
        if self.hub is None:
            interface, drives_channel, radar_channel = "virtual", can, radar_can
            self.can, self.radar_can = f"virtual:{can}", f"virtual:{radar_can}"
        else:
            self.can, self.radar_can = self.hub.channel(can), self.hub.channel(radar_can)
            interface, drives_channel = parse_channel(self.can)
            radar_channel = parse_channel(self.radar_can)[1]
        self.drives = DriveEmulator.for_config(drives_channel, self.config, interface=interface)
        self.radar = RadarEmulator(radar_channel, interface=interface)
        self.world = SimWorld(frame=frame, seed=seed)
        self._server = socket.create_server(("127.0.0.1", gps_port))
        self.gps = f"tcp://127.0.0.1:{self._server.getsockname()[1]}"
        self._client: socket.socket | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def __enter__(self) -> HardwareRig:
        if self.hub is not None:
            self.hub.start()
        self.drives.start()
        self.radar.start()
        for target in (self._accept, self._run):
            thread = threading.Thread(target=target, name=f"rig-{target.__name__}", daemon=True)
            thread.start()
            self._threads.append(thread)
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._server.close()
        for thread in self._threads:
            thread.join(timeout=2.0)
        if self._client is not None:
            self._client.close()
        self.radar.close()
        self.drives.close()
        if self.hub is not None:
            self.hub.close()

    def place(self, frame: LocalFrame, x: float, y: float, yaw: float) -> None:
        """The mower is driven to a pose (rear axle ``x, y`` and ``yaw`` in ``frame``)."""
        with self._lock:
            self.world.place(frame, x, y, yaw)

    def pose(self) -> tuple[float, float, float, float]:
        """Where the mower really is: ``lon, lat``, yaw (counter-clockwise from east) and speed (m/s)."""
        with self._lock:
            lon, lat = self.world.position_wgs84()
            return lon, lat, self.world.vehicle.yaw, self.world.vehicle.v

    def _accept(self) -> None:
        self._server.settimeout(0.2)
        while not self._stop.is_set():
            try:
                client, _ = self._server.accept()
            except (TimeoutError, OSError):
                continue
            with self._lock:
                if self._client is not None:
                    self._client.close()
                self._client = client

    def _actual(self) -> tuple[float, float]:
        """The steering angle and rear axle speed the emulated drives really have."""
        cfg = self.config
        traction = cfg.by_role(Role.TRACTION)
        rear = [self.drives.drive(d.node_id).velocity for d in traction[2:]]
        (steering,) = cfg.by_role(Role.STEERING)
        angle = cfg.counts_to_steering(round(self.drives.drive(steering.node_id).position))
        return angle, cfg.rpm_to_mps(sum(rear) / len(rear))

    def _run(self) -> None:
        next_step = time.monotonic()
        while not self._stop.is_set():
            steer, speed = self._actual()
            with self._lock:
                data = self.world.advance(PHYSICS_DT, steer, speed)
                client = self._client
            if data and client is not None:
                try:
                    client.sendall(data)
                except OSError:
                    with self._lock:
                        self._client = None
            next_step += PHYSICS_DT
            self._stop.wait(max(0.0, next_step - time.monotonic()))
