"""``mower-agent run`` camera options: ``--camera DEVICE|sim|none``, ``--camera-size``, ``--camera-fps``."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from onboard_agent.video.source import CameraSource, parse_size

if TYPE_CHECKING:
    from onboard_agent.video.streamer import VideoStreamer
    from protocol.messages import Telemetry

log = logging.getLogger("mower.video")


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
        "(default: 'sim' with --sim, else 'none')",
    )
    run.add_argument("--camera-size", default="640x480", help="WIDTHxHEIGHT (default 640x480)")
    run.add_argument("--camera-fps", type=float, default=10.0, help="frames per second at most (default 10)")
    run.add_argument("--camera-quality", type=int, default=75, help="JPEG quality 1 to 100 (default 75)")


def camera_options(args: argparse.Namespace) -> CameraOptions:
    """The options, checked; ValueError saying what is wrong."""
    width, height = parse_size(args.camera_size)
    if not 0.2 <= args.camera_fps <= 60:
        raise ValueError(f"--camera-fps {args.camera_fps}: expected 0.2 to 60")
    if not 10 <= args.camera_quality <= 100:
        raise ValueError(f"--camera-quality {args.camera_quality}: expected 10 to 100")
    device = args.camera
    if device not in (None, "sim", "none") and not device.startswith("/dev/"):
        raise ValueError(f"--camera {device!r}: expected a device such as /dev/video0, 'sim' or 'none'")
    return CameraOptions(device, width, height, args.camera_fps, args.camera_quality)


def build_streamer(
    opts: CameraOptions, mower_id: str, sim: bool, pose: Callable[[], Telemetry | None]
) -> VideoStreamer:
    """The streamer with its camera; a device that will not open leaves the mower running without video,
    and the viewer is told why."""
    from onboard_agent.video.streamer import VideoStreamer

    device = opts.device or ("sim" if sim else "none")
    camera: CameraSource | None = None
    reason = "this mower has no camera"
    if device == "sim":
        from onboard_agent.video.sim_camera import SimCamera

        camera = SimCamera(mower_id, pose, opts.width, opts.height)
    elif device != "none":
        from onboard_agent.video.v4l2_camera import V4l2Camera

        try:
            camera = V4l2Camera(device, opts.width, opts.height, opts.fps)
        except (OSError, ImportError) as exc:
            reason = f"the camera could not be opened: {exc}"
            log.error("video: %s; the mower runs without video", reason)
    return VideoStreamer(mower_id, camera, opts.fps, opts.quality, no_camera_reason=reason)
