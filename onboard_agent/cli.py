"""The ``mower-agent`` command: ``simulate`` (the onboard stack against the simulator) and ``run``."""

from __future__ import annotations

import argparse
import faulthandler
import json
import math
import os
import signal
import sys
from dataclasses import replace
from pathlib import Path

from onboard_agent.control.registry import CONTROLLERS, DEFAULT_CONTROLLER
from onboard_agent.video.options import add_camera_arguments, camera_options


def _positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a non-negative number, got {text!r}")
    return value


def _percent(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and 0 <= value <= 100):
        raise argparse.ArgumentTypeError(f"must be a percentage from 0 to 100, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mower-agent", description="mowfleet onboard agent")
    sub = parser.add_subparsers(dest="command", required=True)

    sim = sub.add_parser("simulate", help="drive a plan with the onboard stack against the simulated mower")
    sim.add_argument("plan", help="plan GeoJSON (FeatureCollection of LineStrings in driving order)")
    sim.add_argument("--local", action="store_true", help="coordinates are local metres, not WGS84")
    sim.add_argument("--controller", default=DEFAULT_CONTROLLER, choices=sorted(CONTROLLERS))
    sim.add_argument("--speed", type=_positive, default=1.5, help="m/s (default 1.5)")
    sim.add_argument("--gps-hz", type=_positive, default=5.0, help="GNSS rate (default 5)")
    sim.add_argument("--gps-noise-m", type=_non_negative, default=0.01, help="white noise per axis (m)")
    sim.add_argument("--gps-drift-m", type=_non_negative, default=0.01, help="slow drift RMS per axis (m)")
    sim.add_argument("--latency-s", type=_non_negative, default=0.1, help="GNSS latency (s)")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument(
        "--config", type=Path, default=None, help="the mower's profile file ([vehicle] table, as for run)"
    )
    sim.add_argument(
        "--cut-width",
        type=_positive,
        default=None,
        help="cutting width for coverage (m; default the profile's)",
    )
    sim.add_argument(
        "--settle-s",
        type=_non_negative,
        default=1.0,
        help="seconds after a cusp left out of the cross-track statistics",
    )
    sim.add_argument(
        "--no-dual-antenna", action="store_true", help="no HDT heading: the agent uses the course over ground"
    )
    sim.add_argument(
        "--gnss-event",
        action="append",
        default=[],
        metavar="START:END:float|outage",
        help="RTK float or an outage between START and END seconds (repeatable)",
    )
    sim.add_argument(
        "--field",
        help="field GeoJSON: the missed fraction is of it (default: the plan's 'field'), a plan whose "
        "footprint leaves it or enters an exclusion zone is refused, and the geofence keeps the deck in it",
    )
    sim.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND:ARG@T",
        help="the vehicle or receiver disagrees with the controller from T seconds on (repeatable): "
        "steering_bias:DEG, steering_backlash:DEG, slip:FRACTION, lateral_slip:FRACTION, "
        "latency_jitter:S, lever_arm:M, slope:DEG, wrong_fix:M",
    )
    sim.add_argument("--out", help="write the driven track (GeoJSON, plan format) here")

    run = sub.add_parser("run", help="the real agent (needs the fleet link)")
    run.add_argument("--id", required=True)
    run.add_argument("--sim", action="store_true")
    run.add_argument(
        "--zenoh",
        default="tcp/127.0.0.1:7447",
        help="the router's endpoint, or the routers' separated by commas (the next one when one is lost)",
    )
    run.add_argument("--gps", help="NMEA source: tcp://HOST:PORT or a serial device[@baud]")
    run.add_argument(
        "--can",
        default="socketcan:can0",
        help="CAN channel of the drives: socketcan:can0 (default), or socketcand:CHANNEL@HOST:PORT for a bus "
        "served over TCP (the simulator rig's)",
    )
    run.add_argument(
        "--handshake-timeout-ms",
        type=int,
        default=None,
        help="how long the drives tolerate silence from the controller before they quick-stop "
        "(default 200 ms, the machine's)",
    )
    run.add_argument(
        "--drive-heartbeat-ms",
        type=int,
        default=None,
        help="each drive's heartbeat period; a drive silent for 3 periods is a drive fault (default 100 ms)",
    )
    run.add_argument(
        "--fix-stale-ms",
        type=int,
        default=None,
        help="how long the position may go without a fresh RTK fix before the mower halts (default 500 ms)",
    )
    run.add_argument(
        "--radar-timeout-ms",
        type=int,
        default=None,
        help="how long a radar may be silent before the mower halts as blind (default 500 ms)",
    )
    run.add_argument(
        "--radar",
        help="CAN channel of the ARS408 radars (e.g. socketcan:can1 or socketcand:can1@HOST:PORT), or 'none' "
        "for a mower without radar (reported in telemetry); without it the real agent halts on radar_stale",
    )
    run.add_argument(
        "--time-scale",
        type=_positive,
        default=1.0,
        help="simulation: agent time runs this many times faster than the wall clock",
    )
    run.add_argument(
        "--state-dir",
        type=Path,
        default=None,
        help="where the accepted mission is kept across restarts (default ./data/agent)",
    )
    run.add_argument("--home", default="8.5400,47.3700", help="simulation: lon,lat where the mower waits")
    run.add_argument(
        "--config",
        type=Path,
        default=None,
        help="TOML or JSON file whose [vehicle] table is the mower's profile (default: the default profile)",
    )
    run.add_argument("--cut-width", type=_positive, default=None, help="the deck's cutting width (m)")
    run.add_argument(
        "--battery-pct",
        type=_percent,
        default=None,
        help="simulation: the battery's state of charge at start, 0 to 100 (default 80)",
    )
    run.add_argument(
        "--antenna-height",
        type=float,
        default=0.0,
        help="the GNSS antenna's height above the ground (m): with a receiver that reports roll and pitch "
        "(PASHR), each fix is taken back from the antenna's lean on a slope (default 0: off)",
    )
    run.add_argument(
        "--manual-speed",
        type=_positive,
        default=1.0,
        help="the fastest a manual drive command (the operator's dead-man button) may move the mower, "
        "m/s (default 1.0); a faster one is refused",
    )
    run.add_argument("--seed", type=int, default=0)
    run.add_argument(
        "--link-loss",
        choices=["halt", "continue"],
        default="halt",
        help="what to do when the backend is not heard for the link timeout",
    )
    add_camera_arguments(run)
    rig = sub.add_parser(
        "rig",
        help="the hardware rig for a real agent: emulated drives and radars on a CAN hub (socketcand "
        "protocol) and the simulated receiver's NMEA over TCP, all on 127.0.0.1; commands on stdin",
    )
    rig.add_argument("--home", default="8.5400,47.3700", help="lon,lat where the mower stands at first")
    rig.add_argument(
        "--hub-port", type=int, default=29536, help="the CAN hub's TCP port (default 29536, socketcand's)"
    )
    rig.add_argument("--gps-port", type=int, default=0, help="the NMEA TCP port (default: any free one)")
    rig.add_argument("--seed", type=int, default=0)
    return parser


def _fail(message: str) -> int:
    print(f"mower-agent: {message}", file=sys.stderr)
    return 2


def simulate_main(args: argparse.Namespace) -> int:
    from onboard_agent.control.registry import make_controller
    from onboard_agent.footprint import footprint_problem
    from onboard_agent.plan import PlanError, load_field, load_plan
    from onboard_agent.safety import deck_outline
    from onboard_agent.sim.faults import parse_fault
    from onboard_agent.sim.report import summarize, track_geojson
    from onboard_agent.sim.runner import SimConfig, initial_pose, simulate

    try:
        plan = load_plan(args.plan, local=args.local)
        field = None
        if args.field:
            try:
                doc = json.loads(Path(args.field).read_text())
            except (OSError, json.JSONDecodeError) as exc:
                return _fail(f"{args.field}: cannot read field: {exc}")
            field = load_field(doc, plan.frame)
    except PlanError as exc:
        return _fail(str(exc))

    from onboard_agent.control.base import VehicleParams
    from protocol.vehicle import ProfileError, load_vehicle

    try:
        vehicle = load_vehicle(args.config)
    except ProfileError as exc:
        return _fail(str(exc))
    cut_width = args.cut_width if args.cut_width is not None else vehicle.cut_width_m
    if field is not None:
        problem = footprint_problem(plan, field, cut_width)
        if problem is not None:
            return _fail(f"{args.plan}: the plan does not fit {args.field}: {problem}")
    try:
        events = tuple(_event(text) for text in args.gnss_event)
        faults = tuple(parse_fault(text) for text in args.fault)
    except ValueError as exc:
        return _fail(str(exc))
    cfg = SimConfig(
        speed=args.speed,
        seed=args.seed,
        vehicle=VehicleParams.of(vehicle),
        cutter_offset=vehicle.cutter_offset_m,
        faults=faults,
        geofence_field=field,
    )
    cfg.body_outline = deck_outline(cfg.cutter_offset, cut_width)
    cfg.gnss = replace(
        cfg.gnss,
        rate_hz=args.gps_hz,
        noise_m=args.gps_noise_m,
        drift_m=args.gps_drift_m,
        latency_s=args.latency_s,
        dual_antenna=not args.no_dual_antenna,
        events=events,
    )
    start = _plan_start(args.plan, plan)
    if start is not None:
        cfg.start_pose = start
    controller = make_controller(args.controller, cfg.vehicle, cfg.control_dt)
    run = simulate(plan, controller, cfg)
    stats = {"controller": args.controller, "seed": args.seed}
    stats.update(summarize(run, plan, cut_width=cut_width, settle_s=args.settle_s, field=field))
    if start is None:
        stats["start_pose"] = [round(v, 4) for v in initial_pose(plan)]
    if args.out:
        try:
            Path(args.out).write_text(json.dumps(track_geojson(run, plan, stats)))
        except OSError as exc:
            return _fail(f"{args.out}: cannot write track: {exc.strerror}")
    print(json.dumps(stats))
    return 0


def _event(text: str):
    from onboard_agent.sim.gnss import GnssEvent

    parts = text.split(":")
    try:
        start, end, kind = float(parts[0]), float(parts[1]), parts[2]
    except (IndexError, ValueError):
        raise ValueError(f"--gnss-event {text!r}: expected START:END:float|outage") from None
    if kind not in ("float", "outage") or not end > start:
        raise ValueError(f"--gnss-event {text!r}: expected START < END and kind float or outage")
    return GnssEvent(start, end, kind)


def _plan_start(path: str, plan) -> tuple[float, float, float] | None:
    """A top-level ``"start": [x, y]`` (plan coordinates): the mower starts there facing along the plan."""
    doc = json.loads(Path(path).read_text())
    start = doc.get("start")
    if not (isinstance(start, list) and len(start) >= 2):
        return None
    x, y = float(start[0]), float(start[1])
    if plan.frame is not None:
        x, y = plan.frame.to_local(x, y)
    from onboard_agent.sim.runner import initial_pose

    return float(x), float(y), initial_pose(plan)[2]


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "simulate":
        return simulate_main(args)
    if args.command == "rig":
        return rig_main(args)
    return run_main(args)


def rig_main(args: argparse.Namespace) -> int:
    import logging

    from onboard_agent.sim.rig_process import serve

    try:
        lon, lat = (float(v) for v in args.home.split(","))
    except ValueError:
        return _fail(f"--home {args.home!r}: expected LON,LAT")
    for name in ("hub_port", "gps_port"):
        if not 0 <= getattr(args, name) < 65536:
            return _fail(f"--{name.replace('_', '-')} {getattr(args, name)}: not a TCP port")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        return serve((lon, lat), hub_port=args.hub_port, gps_port=args.gps_port, seed=args.seed)
    except OSError as exc:
        return _fail(f"cannot serve the rig: {exc}")


# the millisecond options of `run` and the range each must lie in: the drives' timings, and how stale the
# receiver and the radars may be (at most 10 s: longer is no safety limit)
MILLISECOND_RANGES = {
    "handshake_timeout_ms": (10, 60000),
    "drive_heartbeat_ms": (10, 60000),
    "fix_stale_ms": (10, 10000),
    "radar_timeout_ms": (10, 10000),
}


def _milliseconds_out_of_range(args: argparse.Namespace) -> str | None:
    """What is wrong with the first millisecond option given outside its range, or None."""
    for name, (low, high) in MILLISECOND_RANGES.items():
        ms = getattr(args, name)
        if ms is not None and not low <= ms <= high:
            return f"--{name.replace('_', '-')} {ms}: expected {low} to {high} ms"
    return None


def run_main(args: argparse.Namespace) -> int:
    from onboard_agent.runtime import RunOptions, run
    from protocol.keys import valid_mower_id
    from protocol.zenoh_config import endpoints

    if not valid_mower_id(args.id):
        return _fail(f"--id {args.id!r}: use letters, digits, '-', '_' or '.' (at most 64)")
    routers = endpoints(args.zenoh)
    if not routers or not all(e.startswith(("tcp/", "tls/")) for e in routers):
        return _fail(
            f"--zenoh {args.zenoh!r}: expected tcp/HOST:PORT or tls/HOST:PORT, or several with commas"
        )
    if any(e.startswith("tls/") for e in routers) and not os.environ.get("MOWER_ZENOH_TLS_ROOT_CA"):
        return _fail(
            f"--zenoh {args.zenoh!r}: TLS needs MOWER_ZENOH_TLS_ROOT_CA (the router's CA certificate)"
        )
    from onboard_agent.canbus import parse_channel

    for option, spec in (("--can", args.can), ("--radar", args.radar)):
        if spec not in (None, "none"):
            try:
                parse_channel(spec)
            except ValueError as exc:
                return _fail(f"{option}: {exc}")
    try:
        lon, lat = (float(v) for v in args.home.split(","))
    except ValueError:
        return _fail(f"--home {args.home!r}: expected LON,LAT")
    from protocol.vehicle import ProfileError, load_vehicle

    try:
        overrides = {} if args.cut_width is None else {"cut_width_m": args.cut_width}
        vehicle = load_vehicle(args.config, overrides)
    except ProfileError as exc:
        return _fail(str(exc))
    from onboard_agent.motors import MotorConfig

    timing = {
        k: v
        for k, v in (
            ("handshake_timeout_ms", args.handshake_timeout_ms),
            ("drive_heartbeat_ms", args.drive_heartbeat_ms),
        )
        if v is not None
    }
    if (wrong := _milliseconds_out_of_range(args)) is not None:
        return _fail(wrong)
    try:
        camera = camera_options(args, args.config)
    except ValueError as exc:
        return _fail(str(exc))
    state_dir = args.state_dir or Path("data") / "agent"
    faulthandler.enable()  # a crash in native code still leaves its Python stack in the log
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1 PID`: all stacks to stderr
    return run(
        RunOptions(
            mower_id=args.id,
            zenoh=args.zenoh,
            sim=args.sim,
            gps=args.gps,
            can=args.can,
            time_scale=args.time_scale,
            state_dir=state_dir,
            home=(lon, lat),
            vehicle=vehicle,
            seed=args.seed,
            link_loss_policy=args.link_loss,
            radar=args.radar,
            motors=MotorConfig(**timing),
            fix_stale_s=None if args.fix_stale_ms is None else args.fix_stale_ms / 1000,
            radar_timeout_s=None if args.radar_timeout_ms is None else args.radar_timeout_ms / 1000,
            battery_pct=args.battery_pct,
            antenna_height_m=args.antenna_height,
            manual_speed_mps=args.manual_speed,
            camera=camera,
        )
    )


if __name__ == "__main__":
    sys.exit(main())
