"""``mower-agent rig``: the hardware rig as a process of its own, for a real agent process to drive.

It serves, on 127.0.0.1 only, a CAN hub (socketcand protocol, :mod:`onboard_agent.sim.can_hub`) with the
emulated drives on one channel and the emulated radars on another, and the simulated receiver's NMEA over
TCP. Once everything listens it prints one JSON line on stdout, the agent's settings::

    {"can": "socketcand:can0@127.0.0.1:29536", "radar": "socketcand:can1@127.0.0.1:29536",
     "gps": "tcp://127.0.0.1:PORT"}

Then it reads commands from stdin, one JSON object a line, and answers each with one line
(``{"ok": true, ...}`` or ``{"ok": false, "error": "..."}``):

- ``{"place": {"lon": LON, "lat": LAT, "yaw_rad": YAW}}``: the mower is driven there (rear axle centre;
  yaw counter-clockwise from east), as an operator brings it to a plan's start;
- ``{"radar": {"sensor": 0, "objects": [[FORWARD, LEFT], ...]}}``: what that radar sees from now on
  (metres in its own frame; ``[]``: nothing);
- ``{"silence": {"sensor": 0, "silent": true}}``: that radar stops sending (stale);
- ``{"pose": null}``: where the mower really is (``lon``, ``lat``, ``yaw_rad``, ``speed_mps``).

It stops at the end of stdin, or on SIGTERM / SIGINT.
"""

from __future__ import annotations

import json
import logging
import math
import signal
import sys
import threading
from typing import Any, TextIO

from onboard_agent.sim.rig import HardwareRig
from protocol.geo import LocalFrame

log = logging.getLogger("mower.rig")


def handle(rig: HardwareRig, frame: LocalFrame, line: str) -> dict[str, Any]:
    """One command line -> its answer."""
    try:
        req = json.loads(line)
        if not isinstance(req, dict) or len(req) != 1:
            raise ValueError("expected an object with one command: place, radar, silence or pose")
        ((name, arg),) = req.items()
        if name == "place":
            lon, lat, yaw = (_number(arg, k) for k in ("lon", "lat", "yaw_rad"))
            x, y = frame.to_local(lon, lat)
            rig.place(frame, x, y, yaw)
            return {"ok": True}
        if name == "radar":
            objects = [(float(p[0]), float(p[1])) for p in arg["objects"]]
            rig.radar.set_objects(_sensor(rig, arg), objects)
            return {"ok": True}
        if name == "silence":
            rig.radar.silence(_sensor(rig, arg), bool(arg.get("silent", True)))
            return {"ok": True}
        if name == "pose":
            lon, lat, yaw, speed = rig.pose()
            return {"ok": True, "lon": lon, "lat": lat, "yaw_rad": yaw, "speed_mps": speed}
        raise ValueError(f"unknown command {name!r}: expected place, radar, silence or pose")
    except (ValueError, TypeError, KeyError, IndexError) as exc:
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}"}


def _number(arg: Any, key: str) -> float:
    value = float(arg[key])
    if not math.isfinite(value):
        raise ValueError(f"{key} must be a finite number")
    return value


def _sensor(rig: HardwareRig, arg: Any) -> int:
    sensor = int(arg.get("sensor", 0))
    if sensor not in rig.radar.sensor_ids:
        raise ValueError(f"no radar with sensor ID {sensor} (the rig has {list(rig.radar.sensor_ids)})")
    return sensor


def serve(
    home: tuple[float, float],
    *,
    hub_port: int,
    gps_port: int,
    seed: int = 0,
    stdin: TextIO = sys.stdin,
    stdout: TextIO = sys.stdout,
) -> int:
    frame = LocalFrame(*home)
    stop = threading.Event()

    def _stop(*_: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    with HardwareRig(
        frame, can="can0", radar_can="can1", seed=seed, hub_port=hub_port, gps_port=gps_port
    ) as rig:
        log.info("rig: drives on %s, radars on %s, NMEA on %s", rig.can, rig.radar_can, rig.gps)
        print(json.dumps({"can": rig.can, "radar": rig.radar_can, "gps": rig.gps}), file=stdout, flush=True)

        def _commands() -> None:
            for line in stdin:
                if line.strip():
                    print(json.dumps(handle(rig, frame, line)), file=stdout, flush=True)
            stop.set()  # the end of stdin: the one who started the rig is gone

        threading.Thread(target=_commands, name="rig-commands", daemon=True).start()
        stop.wait()
    return 0
