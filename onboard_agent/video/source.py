"""What a camera is to the streamer: something that takes a picture now and encodes it as a JPEG."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

CameraKind = Literal["sim", "v4l2"]


@dataclass(frozen=True)
class Capture:
    jpeg: bytes
    captured_at: float  # unix seconds on the mower's wall clock, when the picture was taken
    width: int
    height: int


class CameraSource(Protocol):
    kind: CameraKind
    width: int
    height: int

    def capture(self, quality: int) -> Capture:
        """Takes a picture and encodes it at this JPEG quality (1 to 100); OSError when the camera fails."""
        ...

    def close(self) -> None: ...


def parse_size(text: str) -> tuple[int, int]:
    """``640x480`` -> (640, 480); ValueError saying what is wrong otherwise."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"camera size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise ValueError(f"camera size {text!r}: width and height must be 16 to 4096 pixels")
    return w, h
