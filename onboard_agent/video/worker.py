"""The camera in a process of its own: capture and JPEG encoding off the agent's interpreter.

The agent's control loop, its link's callbacks and the video streamer share one GIL. Drawing and encoding
a 640 x 480 picture holds it for milliseconds at a time, so in the agent's own process each frame would
delay the next control tick and telemetry sample. Here the camera (a V4L2 device or the simulated one)
lives in a child process (a fresh interpreter, never a fork: the parent runs Zenoh's threads) under the
kernel's SCHED_IDLE policy: it gets the CPU only when nothing else wants it, and any other thread that
wakes (the control loop, the link's threads, on a shared machine the backend) takes the CPU from it at
once. A nice value is not enough for that: a niced process keeps the CPU for its time slice after another
thread wakes, and each frame drawn and encoded then delays telemetry by up to a slice (measured with
bench/bench_video.py). Where SCHED_IDLE is not available the process runs at nice 10.

The streamer asks for one frame at a time over a socket pair (the JPEG quality and, for the simulated
camera, the newest pose) and gets the encoded bytes back: the parent only copies them out of the socket and
hands them to Zenoh.

Newest wins here as well: the child takes a picture when it is asked, so no frame waits between capture
and publishing. When the child dies (a driver crash), ``capture`` raises OSError and the next call starts
it again; the streamer backs off a second between failures.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import socket
import subprocess
import sys
from dataclasses import asdict, dataclass
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING

from onboard_agent.video.source import CameraKind, CameraSource, Capture

if TYPE_CHECKING:
    from collections.abc import Callable

    from protocol.messages import Telemetry

log = logging.getLogger("mower.video")

WORKER_NICE = 10  # the camera process's nice value where SCHED_IDLE is not available
START_TIMEOUT_S = 30.0  # the child imports Pillow/OpenCV and opens the device
# one frame; a camera that takes longer has hung (the idle-policy process may wait for the CPU a few
# seconds on a busy machine: that is not a hang)
CAPTURE_TIMEOUT_S = 15.0


@dataclass(frozen=True)
class CameraSpec:
    """What the child opens: ``device`` is "sim" or a V4L2 device path."""

    device: str
    mower_id: str
    width: int
    height: int
    fps: float


def _open(spec: CameraSpec, pose: Callable[[], Telemetry | None]) -> CameraSource:
    if spec.device == "sim":
        from onboard_agent.video.sim_camera import SimCamera

        return SimCamera(spec.mower_id, pose, spec.width, spec.height)
    from onboard_agent.video.v4l2_camera import V4l2Camera

    return V4l2Camera(spec.device, spec.width, spec.height, spec.fps)


def run_idle() -> None:
    """This process below every other for the kernel: SCHED_IDLE (an unprivileged process may lower its
    policy so), else nice 10."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        with contextlib.suppress(OSError):
            os.nice(WORKER_NICE)


def _serve(spec: CameraSpec, conn: Connection) -> None:
    """The child: open the camera, say so, then answer each request with one capture. It opens the
    camera (imports and the device) at the agent's own priority, and only then goes below every other
    process: on a busy machine an idle-policy process may wait seconds for the CPU, and the operator is
    told at once that a camera is missing, not after the machine falls quiet."""
    pose: list[Telemetry | None] = [None]
    try:
        camera = _open(spec, lambda: pose[0])
    except (OSError, ImportError) as exc:
        conn.send(("error", str(exc)))
        return
    run_idle()
    conn.send(("ready", (camera.kind, camera.width, camera.height)))
    try:
        while True:
            try:
                quality, pose[0] = conn.recv()
            except (EOFError, OSError):  # the agent is gone
                return
            try:
                cap = camera.capture(quality)
            except OSError as exc:
                conn.send(("error", str(exc)))
                continue
            conn.send(("frame", (cap.captured_at, cap.width, cap.height)))
            conn.send_bytes(cap.jpeg)
    finally:
        camera.close()


class CameraProcess:
    """A CameraSource whose pictures are taken and encoded in a child process (see the module doc)."""

    def __init__(self, spec: CameraSpec, pose: Callable[[], Telemetry | None] = lambda: None) -> None:
        """Starts the child; ``wait_ready`` (or the first capture) waits until the camera is open."""
        self.spec = spec
        self.pose = pose
        self.kind: CameraKind = "sim" if spec.device == "sim" else "v4l2"
        self.width, self.height = spec.width, spec.height
        self._proc: subprocess.Popen | None = None
        self._conn: Connection | None = None
        self._ready = False
        self._start()

    def _start(self) -> None:
        # a fresh interpreter (`python -m onboard_agent.video.worker`), not a fork of this one (it runs
        # Zenoh's threads) nor multiprocessing's spawn (which would import the agent's main module again)
        parent, child = socket.socketpair()
        spec = json.dumps(asdict(self.spec))
        cmd = [sys.executable, "-m", "onboard_agent.video.worker", str(child.fileno()), spec]
        try:
            proc = subprocess.Popen(cmd, pass_fds=[child.fileno()], stdin=subprocess.DEVNULL)
        finally:
            child.close()
        self._proc, self._conn, self._ready = proc, Connection(parent.detach()), False

    def wait_ready(self) -> None:
        """Until the child has opened the camera; OSError saying why it would not (the child is gone then)."""
        if self._ready:
            return
        if self._conn is None:
            self._start()
        proc, conn = self._proc, self._conn
        assert proc is not None and conn is not None
        try:
            if not conn.poll(START_TIMEOUT_S):
                raise OSError(f"camera {self.spec.device!r} did not open within {START_TIMEOUT_S:g} s")
            what, detail = conn.recv()
        except (EOFError, OSError) as exc:
            self.close()
            raise OSError(f"camera {self.spec.device!r}: the camera process failed ({exc})") from None
        if what != "ready":
            self.close()
            raise OSError(detail)
        self.kind, self.width, self.height = detail
        self._ready = True
        log.info(
            "video: camera %s open (%dx%d) in process %d", self.spec.device, self.width, self.height, proc.pid
        )

    @staticmethod
    def _kill(proc: subprocess.Popen, conn: Connection) -> None:
        conn.close()  # the child sees the pipe end, closes its camera and exits
        try:
            proc.wait(timeout=3)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)

    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def capture(self, quality: int) -> Capture:
        if self._proc is not None and self._proc.poll() is not None:
            self.close()
        self.wait_ready()  # (re)starts a child that is gone; OSError when it will not: the streamer retries
        conn = self._conn
        assert conn is not None
        try:
            conn.send((int(quality), self.pose()))
            if not conn.poll(CAPTURE_TIMEOUT_S):
                self.close()  # hung: the next capture starts it afresh
                raise OSError(f"camera {self.spec.device!r} gave no picture within {CAPTURE_TIMEOUT_S:g} s")
            what, detail = conn.recv()
            if what != "frame":
                raise OSError(detail)  # the camera's own error; the process goes on
            captured_at, width, height = detail
            return Capture(conn.recv_bytes(), captured_at, width, height)
        except (EOFError, BrokenPipeError, ConnectionResetError) as exc:
            self.close()
            raise OSError(f"camera {self.spec.device!r}: the camera process ended ({exc!r})") from None

    def close(self) -> None:
        if self._proc is not None and self._conn is not None:
            self._kill(self._proc, self._conn)
        self._proc = self._conn = None
        self._ready = False


def main(argv: list[str]) -> int:
    """``python -m onboard_agent.video.worker FD SPEC``: the child's side (FD: its end of the socket pair,
    SPEC: the CameraSpec as JSON)."""
    conn = Connection(int(argv[0]))
    try:
        _serve(CameraSpec(**json.loads(argv[1])), conn)
    finally:
        conn.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
