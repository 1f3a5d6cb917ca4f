"""The simulated camera's picture and the frame format; the frame rate's reaction to a lossy link."""

from __future__ import annotations

import argparse
import io
import os
import signal
import time

import pytest
from PIL import Image

from onboard_agent.video.options import CameraOptions, add_camera_arguments, build_streamer, camera_options
from onboard_agent.video.rate import MIN_FPS, AdaptiveRate
from onboard_agent.video.sim_camera import SimCamera
from onboard_agent.video.source import parse_size
from onboard_agent.video.worker import CameraProcess, CameraSpec
from protocol.messages import Telemetry
from protocol.video import FrameHeader, pack_frame, unpack_header
from tests.system.harness import wait_for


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


def _run_args(*argv: str) -> argparse.Namespace:
    ap = argparse.ArgumentParser()
    add_camera_arguments(ap)
    return ap.parse_args(argv)


def test_video_the_camera_device_and_size_come_from_the_config_file_and_the_command_line_wins(tmp_path):
    config = tmp_path / "mower.toml"
    config.write_text('[vehicle]\n[camera]\ndevice = "/dev/video2"\nsize = "1280x720"\nfps = 5\n')
    opts = camera_options(_run_args(), config)
    assert opts == CameraOptions("/dev/video2", 1280, 720, 5.0, 75)
    opts = camera_options(_run_args("--camera", "none", "--camera-size", "320x240"), config)
    assert (opts.device, opts.width, opts.height, opts.fps) == ("none", 320, 240, 5.0)
    assert camera_options(_run_args(), None) == CameraOptions(None, 640, 480, 10.0, 75)


@pytest.mark.parametrize(
    ("table", "error"),
    [
        ('device = "video0"', r"\[camera\] device 'video0': expected a device such as /dev/video0"),
        ('size = "big"', "camera size 'big'"),
        ("fps = 500", r"\[camera\] fps 500: expected 0.2 to 60"),
        ("quality = 3", r"\[camera\] quality 3: expected a JPEG quality"),
        ('resolution = "640x480"', r"unknown keys \['resolution'\]"),
    ],
)
def test_video_a_bad_camera_setting_in_the_config_file_says_where_and_what(tmp_path, table, error):
    config = tmp_path / "mower.toml"
    config.write_text(f"[vehicle]\n[camera]\n{table}\n")
    with pytest.raises(ValueError, match=error):
        camera_options(_run_args(), config)


def test_video_the_simulated_camera_draws_and_encodes_in_a_process_of_its_own_below_every_other():
    tel = Telemetry(mower_id="m1", boot="b", seq=1, t=0.0, lon=8.54, lat=47.37, heading_deg=90)
    cam = CameraProcess(CameraSpec("sim", "m1", 320, 240, 10), lambda: tel)
    try:
        cam.wait_ready()
        assert cam.pid is not None and cam.pid != os.getpid()
        # the kernel runs it only when nothing else wants the CPU: control and telemetry never wait for it
        assert os.sched_getscheduler(cam.pid) == os.SCHED_IDLE
        before = time.time()
        high, low = cam.capture(90), cam.capture(30)
        for cap in (high, low):
            assert Image.open(io.BytesIO(cap.jpeg)).size == (320, 240)
            assert before - 1 <= cap.captured_at <= time.time()
        assert len(low.jpeg) < len(high.jpeg)
        os.kill(cam.pid, signal.SIGKILL)  # the camera's process dies: the next picture starts it again
        wait_for(lambda: cam._proc is not None and cam._proc.poll() is not None, 30, "the process to end")
        assert Image.open(io.BytesIO(cam.capture(75).jpeg)).size == (320, 240)
        assert os.sched_getscheduler(cam.pid) == os.SCHED_IDLE
    finally:
        cam.close()


@pytest.mark.parametrize(
    ("device", "reason"),
    [("/dev/video-absent", "no camera at /dev/video-absent: no such device"), ("/dev/null", "cannot open")],
)
def test_video_a_camera_device_that_is_not_there_leaves_the_mower_without_video_saying_why(device, reason):
    streamer = build_streamer(CameraOptions(device), "m1", sim=False, pose=lambda: None)
    try:
        wait_for(lambda: streamer.info().camera == "none", 60, "the camera to be found missing")
        info = streamer.info()
        assert info.reason is not None and info.reason.startswith("the camera could not be opened: ")
        assert reason in info.reason
    finally:
        streamer.close()
