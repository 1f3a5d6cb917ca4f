"""The camera link end to end: a real `mowfleet serve`, simulated mowers (`mower-agent run --sim`) over Zenoh
TCP on 127.0.0.1, and WebSocket viewers of /api/v1/mowers/{id}/video."""

from __future__ import annotations

import json
import statistics
import time

import httpx
import pytest
import zenoh

from backend.live_client import SocketThread
from protocol import keys
from protocol.video import FrameHeader, unpack_header
from protocol.zenoh_config import session_config
from tests.system.harness import System, wait_for
from tests.system.throttle_proxy import ThrottleProxy


class VideoViewer(SocketThread):
    """A viewer of a mower's camera on its own thread: keeps the text messages, the frames' headers with
    their arrival times, and the close code."""

    def __init__(self, system: System, mower_id: str, token: str | None = None) -> None:
        self.texts: list[dict] = []
        self.frames: list[tuple[float, FrameHeader]] = []  # (arrival, header)
        self.sizes: list[int] = []  # each frame's bytes, header and JPEG, in the order of `frames`
        base = system.base.replace("http", "ws")
        super().__init__(f"{base}/api/v1/mowers/{mower_id}/video", token or system.token, self._keep)

    def _keep(self, msg: str | bytes) -> None:
        if isinstance(msg, bytes):
            self.sizes.append(len(msg))
            self.frames.append((time.time(), unpack_header(msg)))
        else:
            self.texts.append(json.loads(msg))


def start_mower(system: System, mower_id: str, *args: str) -> None:
    system.register(mower_id)
    system.start_agent(mower_id, *args)
    system.wait_online(mower_id, 120)


def zenoh_frames(system: System, mower_id: str) -> tuple[zenoh.Session, list[float]]:
    """A Zenoh session of the test's own beside the backend's, counting the mower's published frames."""
    session = zenoh.open(session_config("client", connect=[system.endpoint]))
    arrivals: list[float] = []
    session.declare_subscriber(keys.video_frame(mower_id), lambda _s: arrivals.append(time.time()))
    return session, arrivals


def test_video_frame_arrives_recent_and_closing_the_last_viewer_stops_the_mower_publishing(sqlite_system):
    system = sqlite_system
    start_mower(system, "cam1")
    session, published = zenoh_frames(system, "cam1")
    try:
        time.sleep(2)
        assert not published, "the mower publishes frames while nobody watches"
        first = VideoViewer(system, "cam1")
        second = VideoViewer(system, "cam1")
        wait_for(lambda: len(first.frames) >= 3 and len(second.frames) >= 3, 120, "frames at both viewers")
        hello = first.texts[0]
        assert (hello["type"], hello["camera"], hello["width"], hello["height"]) == ("hello", "sim", 640, 480)
        # the frames go out as the mower sent them: JPEGs, not compressed again (permessage-deflate is
        # offered by the client and declined for the camera socket)
        assert first.extensions is None
        arrival, header = first.frames[-1]
        # the mower's clock is this machine's: the frame was taken just before it arrived
        assert arrival - 30 < header.captured_at <= arrival + 0.5
        assert [h.seq for _, h in first.frames] == sorted(h.seq for _, h in first.frames)

        first.close()
        n = len(second.frames)
        wait_for(lambda: len(second.frames) > n + 2, 60, "frames still flowing to the remaining viewer")
        second.close()
        # the backend's watch token goes, the mower stops: after a moment no more frames are published
        wait_for(lambda: published and time.time() - published[-1] > 3, 60, "the mower to stop publishing")
        stopped = len(published)
        time.sleep(3)
        assert len(published) == stopped, "the mower kept publishing after the last viewer closed"
    finally:
        session.close()


def test_video_of_a_mower_without_camera_says_so(sqlite_system):
    system = sqlite_system
    start_mower(system, "blind1", "--camera", "none")
    viewer = VideoViewer(system, "blind1")
    wait_for(lambda: viewer.close_code is not None, 60, "the socket to close")
    assert viewer.texts == [{"type": "no_video", "reason": "this mower has no camera"}]
    assert viewer.close_code == 1000 and not viewer.frames


def test_video_of_a_mower_whose_camera_device_is_missing_says_why(sqlite_system):
    system = sqlite_system
    start_mower(system, "blind2", "--camera", "/dev/video-absent")  # it drives on without its camera
    viewer = VideoViewer(system, "blind2")
    wait_for(lambda: viewer.close_code is not None, 60, "the socket to close")
    reason = (
        "the camera could not be opened: no camera at /dev/video-absent: no such device (is it connected?)"
    )
    assert viewer.texts == [{"type": "no_video", "reason": reason}]
    assert viewer.close_code == 1000 and not viewer.frames


def test_video_stream_ends_when_the_viewer_token_is_revoked(system):
    start_mower(system, "cam2")
    system.ok("POST", "/users", json={"username": "vera", "password": "viewer-pass-123", "role": "viewer"})
    token = httpx.post(
        f"{system.base}/api/v1/auth/token",
        data={"username": "vera", "password": "viewer-pass-123"},
        timeout=60,
    ).json()["access_token"]
    viewer = VideoViewer(system, "cam2", token)
    wait_for(lambda: len(viewer.frames) >= 2, 120, "frames for the viewer")
    r = system.api("POST", "/users/vera/revoke-tokens")
    assert r.status_code == 204, r.text
    wait_for(lambda: viewer.close_code is not None, 60, "the stream to end")
    assert viewer.close_code == 4401
    viewer.close()


@pytest.fixture
def real_time_system(tmp_path):
    """The backend on SQLite, its mowers on the wall clock: telemetry at its real rate (5 a second, a few kB)
    rather than ten times that, which alone would fill a weak link."""
    s = System(tmp_path, time_scale=1.0)
    s.start_backend()
    try:
        yield s
    finally:
        s.stop()


def test_video_on_a_congested_link_quality_drops_and_the_newest_frame_wins(real_time_system):
    """The mower's link to the backend goes through a proxy that carries 20 kB a second towards the backend
    (a weak radio link; a 640 x 480 frame at full quality is 10 to 15 kB, ten of them a second). The mower
    lowers the JPEG quality, so its frames get smaller; what the viewer gets is again a frame taken moments
    ago rather than one that waited behind a queue of older ones; telemetry keeps coming; and when the link
    is free again the quality climbs back."""
    system = real_time_system
    proxy = ThrottleProxy(system.zport)
    try:
        system.register("slow1")
        system.start_agent("slow1", zenoh=f"tcp/127.0.0.1:{proxy.port}")
        system.wait_online("slow1", 120)
        viewer = VideoViewer(system, "slow1")
        wait_for(lambda: len(viewer.frames) >= 20, 120, "frames over the free link")
        n_free = len(viewer.frames)
        free_sizes = viewer.sizes[:n_free]
        assert max(h.quality for _, h in viewer.frames[:n_free]) == 75  # the configured quality

        proxy.rate = 20_000
        throttled_at = time.time()
        wait_for(
            lambda: any(h.quality < 75 and h.captured_at > throttled_at for _, h in viewer.frames),
            120,
            "the mower to lower its JPEG quality",
        )
        # the stream settles on what the link carries; then its frames are the newest ones
        first_low = next(
            i for i, (_, h) in enumerate(viewer.frames) if h.quality < 75 and h.captured_at > throttled_at
        )
        wait_for(lambda: len(viewer.frames) >= first_low + 15, 180, "frames over the congested link")
        n = len(viewer.frames)
        congested = viewer.frames[first_low:n]
        congested_sizes = viewer.sizes[first_low:n]
        assert statistics.median(congested_sizes) < 0.9 * statistics.median(free_sizes), (
            free_sizes,
            congested_sizes,
        )
        assert statistics.median(h.quality for _, h in congested) < 75
        seqs = [h.seq for _, h in congested]
        assert seqs == sorted(seqs), "frames came out of order"

        # no stale queue: once the stream has come down to what the link carries, what waited drains and
        # frames arrive moments after they were taken again (a queue of all that was offered would hold each
        # later frame longer than the one before); and none ever waited long
        def recent() -> bool:
            later = viewer.frames[first_low + 5 :]
            return any(arrival - h.captured_at < 2.0 for arrival, h in later)

        wait_for(recent, 180, "a recent frame over the congested link")
        ages = [arrival - h.captured_at for arrival, h in viewer.frames[first_low:]]
        assert max(ages) < 20.0, ages
        # telemetry goes on beside the video, above it in priority
        t_before = system.api("GET", "/mowers/slow1").json()["telemetry"]["t"]
        wait_for(
            lambda: system.api("GET", "/mowers/slow1").json()["telemetry"]["t"] > t_before,
            60,
            "telemetry over the congested link",
        )

        proxy.rate = None
        freed_at = time.time()
        wait_for(
            lambda: any(h.quality == 75 and h.captured_at > freed_at for _, h in viewer.frames),
            120,
            "the quality to climb back on the free link",
        )
        viewer.close()
    finally:
        proxy.close()
