"""Publishes the camera's frames on ``mowfleet/v1/mower/{id}/video/frame`` while someone watches.

- On demand only: the backend holds the liveliness token ``mowfleet/v1/server/video-watch/{id}`` while at
  least one person has the mower's camera open; the streamer takes pictures only while it sees the token
  (and stops when it goes, also when the backend dies or the link drops).
- Its own process for capture and encoding (worker.py: off the agent's GIL, under SCHED_IDLE), and its own
  thread that asks it for each frame and publishes it: no picture is drawn or encoded on the control loop
  or the link's threads, nor in their interpreter. That thread is not niced: it holds the agent's GIL
  for a moment per frame, and a niced thread the kernel keeps waiting while it holds the GIL would keep
  the control loop waiting with it.
- Below telemetry: the publisher has Zenoh priority DATA_LOW (telemetry and events have DATA) and
  CongestionControl.DROP, so a full queue drops a frame rather than blocking or delaying anything.
- Newest wins: each frame is taken when it is due and sent at once (express); none waits in a queue of
  ours, so none goes out behind a staler one.
- Frame rate and JPEG quality follow the backend's receive reports (``.../video/ack``, rate.py): they drop
  when frames go missing or lag, or when no report comes, and climb back when all arrive.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import zenoh

from onboard_agent.video.rate import AdaptiveRate
from onboard_agent.video.source import CameraSource
from protocol import keys
from protocol.messages import ProtocolError, decode
from protocol.video import FrameHeader, VideoAck, VideoInfo, pack_frame

log = logging.getLogger("mower.video")

REPORT_SILENCE_S = 2.0  # no receive report for this long while streaming: back off as if congested
MAX_LAG_S = 1.0  # the backend's newest frame is this far behind what we sent: back off
INFO_WAIT_S = 2.0  # how long a camera query waits for the camera to open at start-up


class VideoStreamer:
    def __init__(
        self,
        mower_id: str,
        camera: CameraSource | None,
        fps: float = 10.0,
        quality: int = 75,
        no_camera_reason: str = "this mower has no camera",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.mower_id = mower_id
        self.camera = camera
        self.no_camera_reason = no_camera_reason
        self.rate = AdaptiveRate(max_fps=fps, max_quality=quality)
        self.clock = clock
        self.watched = threading.Event()
        self.sent = 0  # frames published since the agent started (all streams)
        self.capture_errors = 0
        self._stop = threading.Event()
        self._pub: zenoh.Publisher | None = None
        self._ack: VideoAck | None = None
        self._ack_lock = threading.Lock()
        self._opened = threading.Event()  # the camera's process has said whether the camera opened
        self._thread: threading.Thread | None = None
        if camera is None:
            self._opened.set()
        else:
            self._thread = threading.Thread(target=self._run, name="video", daemon=True)
            self._thread.start()

    # -- what the backend asks -------------------------------------------------------------------------
    def info(self) -> VideoInfo:
        self._opened.wait(INFO_WAIT_S)  # just after start-up: whether the camera opens, or why not
        if self.camera is None:
            return VideoInfo(camera="none", reason=self.no_camera_reason)
        c = self.camera
        return VideoInfo(camera=c.kind, width=c.width, height=c.height, fps=self.rate.max_fps)

    # -- the link's session ----------------------------------------------------------------------------
    def declare(self, session: zenoh.Session) -> list:
        """Called by the link when its session opens; returns what to undeclare when it closes."""
        if self.camera is None:
            return []
        mid = self.mower_id
        self._pub = session.declare_publisher(
            keys.video_frame(mid),
            priority=zenoh.Priority.DATA_LOW,
            congestion_control=zenoh.CongestionControl.DROP,
            express=True,
        )
        watch = session.liveliness().declare_subscriber(keys.video_watch(mid), self._on_watch, history=True)
        ack = session.declare_subscriber(keys.video_ack(mid), self._on_ack)
        return [watch, ack, self._pub]

    def _on_watch(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self.watched.set()
        else:
            self.watched.clear()

    def _on_ack(self, sample: zenoh.Sample) -> None:
        try:
            ack = decode(VideoAck, sample.payload.to_bytes(), 512)
        except ProtocolError:
            return
        with self._ack_lock:
            prev = self._ack
            if prev is not None:
                # reports that came while no frame was due (at a low frame rate, several a frame): their
                # counts add up, or the frames they counted would look lost and the rate never climb back
                ack = VideoAck(
                    last_seq=max(prev.last_seq, ack.last_seq), received=prev.received + ack.received, t=ack.t
                )
            self._ack = ack

    def close(self) -> None:
        self._stop.set()
        self.watched.set()  # wakes the thread
        if self._thread is not None:
            self._thread.join(timeout=2)
        if self.camera is not None:
            self.camera.close()

    # -- the streaming thread ----------------------------------------------------------------------------
    def _run(self) -> None:
        # not niced: this thread takes the agent's GIL (briefly, per frame), and a thread the kernel keeps
        # waiting while it holds the GIL would keep the control loop waiting too; the CPU-heavy part,
        # capture and encoding, runs under SCHED_IDLE in the camera's own process
        opened = self._open_camera()
        self._opened.set()
        if not opened:
            return
        while not self._stop.is_set():
            if not self.watched.wait(0.5):
                continue
            if self._stop.is_set():
                return
            log.info("video: streaming (someone watches)")
            self._stream()
            log.info("video: stopped (nobody watches)")

    def _open_camera(self) -> bool:
        """Waits for a camera in its own process (worker.py) to open; without it the mower has no video and
        says why."""
        wait = getattr(self.camera, "wait_ready", None)
        if wait is None:
            return True
        try:
            wait()
        except OSError as exc:
            self.no_camera_reason = f"the camera could not be opened: {exc}"
            log.error("video: %s; the mower runs without video", self.no_camera_reason)
            camera, self.camera = self.camera, None
            if camera is not None:
                camera.close()
            return False
        return True

    def _stream(self) -> None:
        assert self.camera is not None
        self.rate.reset()
        seq, acked_seq, last_report = 0, -1, self.clock()
        with self._ack_lock:
            self._ack = None
        while self.watched.is_set() and not self._stop.is_set():
            due = self.clock()
            pub = self._pub
            try:
                cap = self.camera.capture(self.rate.quality)
            except OSError as exc:
                self.capture_errors += 1
                if self.capture_errors in (1, 10) or self.capture_errors % 100 == 0:
                    log.warning("video: capture failed (%s), %d times so far", exc, self.capture_errors)
                self._stop.wait(1.0)
                continue
            header = FrameHeader(cap.captured_at, seq, cap.width, cap.height, self.rate.quality)
            try:
                if pub is not None:
                    pub.put(pack_frame(header, cap.jpeg))
                    self.sent += 1
            except Exception as exc:  # the session closing underneath us
                log.debug("video frame not sent: %s", exc)
            seq += 1
            with self._ack_lock:
                ack, self._ack = self._ack, None
            now = self.clock()
            if ack is not None:
                if ack.last_seq > acked_seq:
                    self.rate.report(ack.last_seq - acked_seq, ack.received)
                    acked_seq = ack.last_seq
                if (seq - 1 - ack.last_seq) > self.rate.fps * MAX_LAG_S:
                    self.rate.report(1, 0)  # the receiver lags: frames wait somewhere on the way
                last_report = now
            elif now - last_report > REPORT_SILENCE_S:
                self.rate.report(1, 0)
                last_report = now
            self._stop.wait(max(0.0, due + 1.0 / self.rate.fps - self.clock()))
