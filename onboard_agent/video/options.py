"""``mower-agent run`` camera options: ``--camera DEVICE|sim|none``, ``--camera-size``, ``--camera-fps``,
``--camera-quality``, or the ``[camera]`` table of the mower's ``--config`` file::

    [camera]
    device = "/dev/video0"   # a V4L2 device, "sim" or "none"
    size = "1280x720"        # WIDTHxHEIGHT; the device may give the nearest size it supports
    fps = 10
    quality = 75

An option given on the command line wins over the file.
"""

from __future__ import annotations

import argparse
import json
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from onboard_agent.video.source import CameraSource, parse_size

if TYPE_CHECKING:
    from onboard_agent.video.streamer import VideoStreamer
    from protocol.messages import Telemetry

DEFAULTS: dict[str, Any] = {"device": None, "size": "640x480", "fps": 10.0, "quality": 75}


@dataclass(frozen=True)
class CameraOptions:
    device: str | None = None  # a V4L2 device, "sim", "none"; None: "sim" in simulation, else "none"
    width: int = 640
    height: int = 480
    fps: float = 10.0
    quality: int = 75


def add_camera_arguments(run: argparse.ArgumentParser) -> None:
    run.add_argument(
        "--camera",
        default=None,
        help="the camera: a V4L2 device such as /dev/video0, 'sim' (a generated picture), or 'none' "
        "(default: the --config file's [camera] device, else 'sim' with --sim, else 'none')",
    )
    run.add_argument("--camera-size", default=None, help="WIDTHxHEIGHT (default 640x480)")
    run.add_argument("--camera-fps", type=float, default=None, help="frames per second at most (default 10)")
    run.add_argument("--camera-quality", type=int, default=None, help="JPEG quality 10 to 100 (default 75)")


def camera_table(config: Path | None) -> dict[str, Any]:
    """The ``[camera]`` table of the mower's config file (TOML, or JSON by its name), {} without one."""
    if config is None:
        return {}
    try:
        text = Path(config).read_text()
        doc = json.loads(text) if str(config).endswith(".json") else tomllib.loads(text)
    except (OSError, ValueError) as exc:  # tomllib's and json's decode errors are ValueErrors
        raise ValueError(f"{config}: cannot read the camera settings: {exc}") from None
    table = doc.get("camera", {}) if isinstance(doc, dict) else {}
    if not isinstance(table, dict):
        raise ValueError(f"{config}: [camera] must be a table")
    unknown = sorted(set(table) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"{config}: [camera] has unknown keys {unknown}; expected {sorted(DEFAULTS)}")
    return table


def camera_options(args: argparse.Namespace, config: Path | None = None) -> CameraOptions:
    """The options (command line over the config file's [camera] table over the defaults), checked;
    ValueError saying what is wrong."""
    table = camera_table(config)
    given = {"device": args.camera, "size": args.camera_size, "fps": args.camera_fps}
    given["quality"] = args.camera_quality
    where = {k: f"--camera-{k}" if k != "device" else "--camera" for k in DEFAULTS}
    v: dict[str, Any] = {}
    for k, default in DEFAULTS.items():
        if given[k] is not None:
            v[k] = given[k]
        elif k in table:
            v[k], where[k] = table[k], f"{config} [camera] {k}"
        else:
            v[k] = default
    if not isinstance(v["size"], str):
        raise ValueError(f"{where['size']} {v['size']!r}: expected WIDTHxHEIGHT, e.g. 640x480")
    width, height = parse_size(v["size"])
    fps, quality, device = v["fps"], v["quality"], v["device"]
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not 0.2 <= fps <= 60:
        raise ValueError(f"{where['fps']} {fps!r}: expected 0.2 to 60 frames a second")
    if isinstance(quality, bool) or not isinstance(quality, int) or not 10 <= quality <= 100:
        raise ValueError(f"{where['quality']} {quality!r}: expected a JPEG quality of 10 to 100")
    if device is not None and (
        not isinstance(device, str) or (device not in ("sim", "none") and not device.startswith("/dev/"))
    ):
        raise ValueError(
            f"{where['device']} {device!r}: expected a device such as /dev/video0, 'sim' or 'none'"
        )
    return CameraOptions(device, width, height, float(fps), quality)


def build_streamer(
    opts: CameraOptions, mower_id: str, sim: bool, pose: Callable[[], Telemetry | None]
) -> VideoStreamer:
    """The streamer with its camera, which runs in a process of its own (worker.py); a device that will
    not open leaves the mower running without video, and the viewer is told why (streamer.py)."""
    from onboard_agent.video.streamer import VideoStreamer

    device = opts.device or ("sim" if sim else "none")
    camera: CameraSource | None = None
    if device != "none":
        from onboard_agent.video.worker import CameraProcess, CameraSpec

        spec = CameraSpec(device, mower_id, opts.width, opts.height, opts.fps)
        camera = CameraProcess(spec, pose)  # opens in its own process; a failure shows on the first frame
    return VideoStreamer(mower_id, camera, opts.fps, opts.quality)
