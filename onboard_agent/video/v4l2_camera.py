"""A V4L2 camera (``/dev/video0``) through OpenCV (opencv-python-headless, pinned in pyproject.toml), which is
imported only when a camera is configured. It runs inside the camera's process (worker.py)."""

from __future__ import annotations

import os
import stat
import time
from collections.abc import Callable

from onboard_agent.video.source import CameraKind, Capture


def _device_mode(device: str) -> int | None:
    try:
        return os.stat(device).st_mode
    except FileNotFoundError:
        return None


class V4l2Camera:
    kind: CameraKind = "v4l2"

    def __init__(
        self, device: str, width: int, height: int, fps: float, clock: Callable[[], float] = time.time
    ) -> None:
        mode = _device_mode(device)
        if mode is None:
            raise OSError(f"no camera at {device}: no such device (is it connected?)")
        if not stat.S_ISCHR(mode):
            raise OSError(f"no camera at {device}: it is not a device")
        import cv2  # opencv-python-headless: only on a mower with a camera

        self._cv2 = cv2
        self.device = device
        self.clock = clock
        cap = cv2.VideoCapture(device, cv2.CAP_V4L2)
        if not cap.isOpened():
            raise OSError(f"cannot open camera {device!r} (is it connected, and readable by this user?)")
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        cap.set(cv2.CAP_PROP_FPS, fps)
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # the newest picture, not one that waited in the driver
        self._cap = cap
        self.width = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)) or width
        self.height = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) or height

    def capture(self, quality: int) -> Capture:
        ok, frame = self._cap.read()
        captured_at = self.clock()
        if not ok or frame is None:
            raise OSError(f"camera {self.device!r} gave no picture")
        ok, buf = self._cv2.imencode(".jpg", frame, [self._cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise OSError("JPEG encoding failed")
        h, w = frame.shape[:2]
        return Capture(buf.tobytes(), captured_at, w, h)

    def close(self) -> None:
        self._cap.release()
