"""The video link's wire formats: camera frames, the camera's description, and the receiver's reports.

A frame on ``mowfleet/v1/mower/{id}/video/frame`` is a 24-byte little-endian header and a JPEG:

    offset  size  field
    0       4     magic ``MFV1``
    4       8     capture time, unix seconds (float64, the mower's wall clock)
    12      4     sequence number (uint32, from 0 at each stream start)
    16      2     width (pixels)
    18      2     height (pixels)
    20      1     JPEG quality it was encoded at (1 to 100)
    21      3     reserved (zero)
    24      ...   the JPEG

The backend relays these bytes unchanged as binary WebSocket messages, so the browser reads the same header.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Literal

from pydantic import Field

from protocol.messages import _Msg

MAGIC = b"MFV1"
HEADER = struct.Struct("<4sdIHHB3x")
HEADER_BYTES = HEADER.size  # 24
MAX_FRAME_BYTES = 2_000_000  # one 640 x 480 JPEG is 20 to 60 kB; anything past this is not ours
MAX_INFO_BYTES = 4096


@dataclass(frozen=True)
class FrameHeader:
    captured_at: float
    seq: int
    width: int
    height: int
    quality: int


def pack_frame(h: FrameHeader, jpeg: bytes) -> bytes:
    return HEADER.pack(MAGIC, h.captured_at, h.seq & 0xFFFFFFFF, h.width, h.height, h.quality) + jpeg


def unpack_header(frame: bytes | bytearray | memoryview) -> FrameHeader:
    """The header of a frame; ValueError if it is not one of ours."""
    if len(frame) < HEADER_BYTES or len(frame) > MAX_FRAME_BYTES:
        raise ValueError(f"a video frame has {HEADER_BYTES} to {MAX_FRAME_BYTES} bytes, got {len(frame)}")
    magic, captured_at, seq, width, height, quality = HEADER.unpack_from(frame)
    if magic != MAGIC:
        raise ValueError(f"not a video frame (magic {magic!r})")
    return FrameHeader(captured_at, seq, width, height, quality)


class VideoInfo(_Msg):
    """The agent's answer on ``.../video/info``: its camera, or why it has none."""

    camera: Literal["none", "sim", "v4l2"]
    width: int = Field(default=0, ge=0, le=8192)
    height: int = Field(default=0, ge=0, le=8192)
    fps: float = Field(default=0.0, ge=0, le=120)
    reason: str | None = None  # with camera "none": why (not fitted, or the device would not open)


class VideoAck(_Msg):
    """The backend's receive report on ``.../video/ack`` (twice a second while it relays a stream)."""

    last_seq: int = Field(ge=-1)  # the newest frame it got (-1: none yet)
    received: int = Field(ge=0)  # frames it got since its previous report
    t: float  # backend clock, unix seconds
