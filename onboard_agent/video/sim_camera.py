"""The simulated mower's camera: a generated picture showing the mower's id, the capture time and its pose.

The capture time is drawn on the picture and carried in the frame header, so a viewer (or a test) can
tell how old what it sees is.
"""

from __future__ import annotations

import io
import math
import time
from collections.abc import Callable
from datetime import UTC, datetime

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from onboard_agent.video.source import CameraKind, Capture
from protocol.messages import Telemetry


def _background(width: int, height: int) -> Image.Image:
    """Sky over grass, as an RGB picture (made once)."""
    rows = np.linspace(0.0, 1.0, height)[:, None]
    sky = np.array([120, 170, 230]) * (1 - rows) + np.array([200, 220, 240]) * rows
    grass = np.array([60, 140, 50]) * (1 - rows) + np.array([30, 90, 30]) * rows
    horizon = height * 0.45
    img = np.where((np.arange(height)[:, None] < horizon)[..., None], sky[:, None, :], grass[:, None, :])
    img = np.broadcast_to(img, (height, width, 3)).astype(np.uint8)
    return Image.fromarray(np.ascontiguousarray(img), "RGB")


class SimCamera:
    kind: CameraKind = "sim"

    def __init__(
        self,
        mower_id: str,
        pose: Callable[[], Telemetry | None],
        width: int = 640,
        height: int = 480,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.mower_id = mower_id
        self.pose = pose
        self.width, self.height = width, height
        self.clock = clock
        self._background = _background(width, height)
        font_px = max(12, height // 20)
        self._font = ImageFont.load_default(size=font_px)
        self._line_h = font_px + 6

    def capture(self, quality: int) -> Capture:
        captured_at = self.clock()
        img = self._background.copy()
        draw = ImageDraw.Draw(img)
        tel = self.pose()
        heading = tel.heading_deg if tel is not None else 0.0
        # a mark on the horizon that moves as the mower turns, and one that moves with time: a live picture
        x = (1 - ((heading % 360) / 360)) * self.width
        y = self.height * 0.45
        draw.polygon([(x, y - 20), (x - 12, y), (x + 12, y)], fill=(240, 240, 240))
        sweep = (captured_at % 2.0) / 2.0 * self.width
        draw.rectangle([sweep - 3, self.height - 12, sweep + 3, self.height - 2], fill=(250, 200, 40))
        stamp = datetime.fromtimestamp(captured_at, UTC).strftime("%Y-%m-%d %H:%M:%S.%f")[:-3] + " UTC"
        lines = [f"mower {self.mower_id}", stamp]
        if tel is not None:
            lines.append(f"{tel.lat:.6f} N  {tel.lon:.6f} E  heading {heading:.0f} deg")
            lines.append(f"{tel.speed_mps:+.2f} m/s  {'cutting' if tel.cutting else 'not cutting'}")
        else:
            lines.append("no pose yet")
        line_h = self._line_h
        for i, text in enumerate(lines):
            draw.text((12 + 1, 10 + i * line_h + 1), text, font=self._font, fill=(0, 0, 0))
            draw.text((12, 10 + i * line_h), text, font=self._font, fill=(255, 255, 255))
        if not math.isfinite(captured_at):
            raise OSError("the clock gave no time")
        out = io.BytesIO()
        img.save(out, "JPEG", quality=quality)
        return Capture(out.getvalue(), captured_at, self.width, self.height)

    def close(self) -> None:
        pass
