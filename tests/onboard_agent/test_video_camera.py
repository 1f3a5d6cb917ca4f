"""The simulated camera's picture and the frame format; the frame rate's reaction to a lossy link."""

from __future__ import annotations

import io

import pytest
from PIL import Image

from onboard_agent.video.rate import MIN_FPS, AdaptiveRate
from onboard_agent.video.sim_camera import SimCamera
from onboard_agent.video.source import parse_size
from protocol.messages import Telemetry
from protocol.video import FrameHeader, pack_frame, unpack_header


def test_video_a_simulated_frame_is_a_jpeg_of_the_asked_size_and_carries_its_capture_time():
    tel = Telemetry(mower_id="m1", boot="b", seq=1, t=0.0, lon=8.54, lat=47.37, heading_deg=90)
    cam = SimCamera("m1", lambda: tel, 640, 480, clock=lambda: 1_800_000_000.25)
    cap = cam.capture(quality=70)
    img = Image.open(io.BytesIO(cap.jpeg))
    assert (img.format, img.size) == ("JPEG", (640, 480))
    frame = pack_frame(FrameHeader(cap.captured_at, 7, cap.width, cap.height, 70), cap.jpeg)
    h = unpack_header(frame)
    assert (h.captured_at, h.seq, h.width, h.height, h.quality) == (1_800_000_000.25, 7, 640, 480, 70)
    assert frame[24:] == cap.jpeg


def test_video_something_else_is_not_taken_for_a_frame():
    with pytest.raises(ValueError, match="not a video frame"):
        unpack_header(b"X" * 40)
    with pytest.raises(ValueError, match="bytes"):
        unpack_header(b"MFV1")


def test_video_rate_and_quality_drop_when_frames_go_missing_and_climb_back_when_all_arrive():
    r = AdaptiveRate(max_fps=10, max_quality=75)
    r.report(sent=10, received=4)
    assert r.fps == 5 and r.quality == 60 and r.congested()
    for _ in range(5):
        r.report(sent=10, received=0)
    assert r.fps == MIN_FPS
    for _ in range(30):
        r.report(sent=5, received=5)
    assert (r.fps, r.quality) == (10, 75) and not r.congested()


@pytest.mark.parametrize("text", ["640", "axb", "8x8", "640x480x3"])
def test_video_a_bad_camera_size_says_what_is_wrong(text):
    with pytest.raises(ValueError, match="camera size"):
        parse_size(text)
