"""`mower-agent run`: the agent's main loop with its link, on the real machine or as a simulated mower.

The loop ticks at the control rate. In simulation the agent's time runs ``time_scale`` times faster than
the wall clock (a demo mission ends in minutes); the link's timeouts stay in wall seconds.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from onboard_agent.agent import AgentConfig, MowerAgent
from onboard_agent.link import AgentLink
from onboard_agent.motors.config import MotorConfig
from onboard_agent.video.options import CameraOptions, build_streamer
from onboard_agent.video.streamer import VideoStreamer
from protocol.geo import LocalFrame
from protocol.messages import Reply
from protocol.vehicle import DEFAULT_PROFILE, VehicleProfile
from protocol.zenoh_config import tls_files

log = logging.getLogger("mower.runtime")


@dataclass
class RunOptions:
    mower_id: str
    zenoh: str = "tcp/127.0.0.1:7447"
    sim: bool = False
    gps: str | None = None
    can: str = "socketcan:can0"  # the drives' CAN channel (onboard_agent.canbus)
    time_scale: float = 1.0
    state_dir: Path | None = None
    home: tuple[float, float] = (8.5400, 47.3700)
    vehicle: VehicleProfile = DEFAULT_PROFILE
    seed: int = 0
    link_loss_policy: str = "halt"
    radar: str | None = None  # CAN channel of the ARS408 radars, or "none" for a mower without radar
    motors: MotorConfig | None = None  # the drives (default MotorConfig(): the machine's timings)
    fix_stale_s: float | None = None  # how old the last RTK fix may be (default the supervisor's)
    radar_timeout_s: float | None = None  # how long a radar may be silent (default the supervisor's)
    battery_pct: float | None = None  # simulation: the battery's charge at start (default the model's)
    antenna_height_m: float = 0.0  # the GNSS antenna above the ground, for tilt compensation (0: off)
    manual_speed_mps: float = 1.0  # the fastest a manual drive command may move the mower
    camera: CameraOptions | None = None  # the camera (default: simulated with sim, else none)


def build(opts: RunOptions) -> tuple[MowerAgent, AgentLink, VideoStreamer]:
    config = AgentConfig(
        mower_id=opts.mower_id,
        state_dir=opts.state_dir,
        home=opts.home,
        vehicle=opts.vehicle,
        link_loss_policy=opts.link_loss_policy,
        radar="none" if opts.radar == "none" else "required",
        battery_pct=opts.battery_pct if opts.sim else None,
        antenna_height_m=opts.antenna_height_m,
        manual_speed_mps=opts.manual_speed_mps,
        fix_stale_s=AgentConfig.fix_stale_s if opts.fix_stale_s is None else opts.fix_stale_s,
        radar_timeout_s=AgentConfig.radar_timeout_s if opts.radar_timeout_s is None else opts.radar_timeout_s,
    )
    radar = None
    if opts.radar not in (None, "none"):
        from onboard_agent.radar.driver import RadarDriver

        radar = RadarDriver(opts.radar)
        radar.start()
    elif opts.radar is None and not opts.sim:
        log.warning("no --radar: the mower halts on radar_stale (--radar none drives without one)")
    if opts.sim:
        from onboard_agent.motors import SimulatedDrives
        from onboard_agent.sim.world import SimWorld

        world = SimWorld(frame=LocalFrame(*opts.home), seed=opts.seed, profile=opts.vehicle)
        agent = MowerAgent(config, motors=SimulatedDrives(), world=world, radar=radar)
    else:
        if not opts.gps:
            raise SystemExit("mower-agent run: the real agent needs --gps (or use --sim)")
        from onboard_agent.gps.source import open_source
        from onboard_agent.motors import CanDrives

        motors = CanDrives(opts.can, opts.motors)
        motors.start()
        agent = MowerAgent(config, motors=motors, nmea_source=open_source(opts.gps), radar=radar)
    link = AgentLink(
        opts.mower_id,
        opts.zenoh,
        agent,
        user=os.environ.get("MOWER_ZENOH_USER", ""),
        password=os.environ.get("MOWER_ZENOH_PASSWORD", ""),
        tls=tls_files(
            os.environ.get("MOWER_ZENOH_TLS_ROOT_CA", ""),
            os.environ.get("MOWER_ZENOH_TLS_CERT", ""),
            os.environ.get("MOWER_ZENOH_TLS_KEY", ""),
        ),
        extra={"sim": lambda payload: sim_control(agent, payload)} if opts.sim else None,
    )
    # the camera's pose is the newest telemetry sample's (the simulated camera draws it)
    video = build_streamer(
        opts.camera or CameraOptions(), opts.mower_id, opts.sim, lambda: link.ring[-1] if link.ring else None
    )
    link.extra["video/info"] = lambda _payload: video.info()
    link.on_open.append(video.declare)
    agent.publish_telemetry = link.publish_telemetry
    agent.publish_event = link.publish_event
    agent.link_age = link.link_age
    return agent, link, video


def sim_control(agent: MowerAgent, payload: bytes) -> Reply:
    """Simulation only: inject faults (``{"gnss": "fixed|float|outage", "obstacle_m": 1.5 | null}``)."""
    try:
        req = json.loads(payload or b"{}")
        if not isinstance(req, dict):
            raise ValueError("expected an object")
        with agent.lock:
            if "gnss" in req:
                agent.world.set_gnss(str(req["gnss"]))
            if "obstacle_m" in req:
                v = req["obstacle_m"]
                agent.world.faults.obstacle_m = None if v is None else float(v)
    except (ValueError, TypeError) as exc:
        return Reply(accepted=False, reason=f"bad sim control: {exc}")
    return Reply(accepted=True)


def run_loop(agent: MowerAgent, stop: threading.Event, time_scale: float = 1.0) -> None:
    """Ticks the agent at its control rate until ``stop`` is set (agent time = wall time x time_scale)."""
    dt = 1.0 / agent.config.control_hz
    period = dt / time_scale
    next_tick = time.monotonic()
    while not stop.is_set():
        try:
            agent.tick(dt)
        except Exception:  # a fault in the loop itself: fail safe (stop), report, keep the link up
            log.exception("control loop fault: drives stopped")
            try:
                agent.motors.quick_stop()
            except Exception:
                log.exception("could not stop the drives: their handshake watchdog will")
        next_tick += period
        delay = next_tick - time.monotonic()
        if delay > 0:
            stop.wait(delay)
        elif delay < -1.0:  # far behind (machine busy): do not try to catch up in a burst
            next_tick = time.monotonic()


def run(opts: RunOptions) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    agent, link, video = build(opts)
    stop = threading.Event()

    def _stop(*_):
        stop.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    link.start()
    log.info(
        "mower %s: %s, link to %s, time scale %g",
        opts.mower_id,
        "simulated" if opts.sim else "real",
        opts.zenoh,
        opts.time_scale,
    )
    try:
        run_loop(agent, stop, opts.time_scale)
    finally:
        with agent.lock:
            agent.motors.stop()
            agent._save()
        link.close()
        video.close()
        agent.motors.close()
        agent.vehicle.close()
        if agent.radar is not None:
            agent.radar.close()
    return 0
