"""The camera link end to end: a real `mowfleet serve`, simulated mowers (`mower-agent run --sim`) over Zenoh
TCP on 127.0.0.1, and WebSocket viewers of /api/v1/mowers/{id}/video."""

from __future__ import annotations

import json
import time

import httpx
import zenoh

from backend.live_client import SocketThread
from protocol import keys
from protocol.video import unpack_header
from protocol.zenoh_config import session_config
from tests.system.harness import System, wait_for


class VideoViewer(SocketThread):
    """A viewer of a mower's camera on its own thread: keeps the text messages, the frames' headers with
    their arrival times, and the close code."""

    def __init__(self, system: System, mower_id: str, token: str | None = None) -> None:
        self.texts: list[dict] = []
        self.frames: list[tuple[float, object]] = []  # (arrival, header)
        base = system.base.replace("http", "ws")
        super().__init__(f"{base}/api/v1/mowers/{mower_id}/video", token or system.token, self._keep)

    def _keep(self, msg: str | bytes) -> None:
        if isinstance(msg, bytes):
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
