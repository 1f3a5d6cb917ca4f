"""The video relay: mowers' camera frames to the browsers that watch them, over the backend's Zenoh session.

A mower streams only while the backend holds ``mowfleet/v1/server/video-watch/{id}`` (a liveliness
token): the relay declares it, with a subscriber on the mower's ``.../video/frame``, when the first viewer
of that mower joins, and undeclares both when the last one leaves.

Frames are not decoded: the Zenoh callback checks the header, keeps the bytes as each viewer's newest
frame (a slow viewer skips frames instead of queueing stale ones) and wakes the viewers on the event loop.
Twice a second the relay tells the mower how many frames arrived (``.../video/ack``); the mower lowers
its frame rate and quality when frames go missing.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from dataclasses import dataclass, field

import zenoh

from protocol import keys
from protocol.messages import ProtocolError, decode, encode
from protocol.video import MAX_FRAME_BYTES, MAX_INFO_BYTES, VideoAck, VideoInfo, unpack_header

log = logging.getLogger("mowfleet.video")

ACK_PERIOD_S = 0.5


@dataclass(eq=False)
class Viewer:
    mower_id: str
    frame: bytes | None = None  # the newest frame not yet sent to this viewer
    ready: asyncio.Event = field(default_factory=asyncio.Event)

    async def next_frame(self) -> bytes:
        await self.ready.wait()
        self.ready.clear()
        frame, self.frame = self.frame, None
        return frame or b""


@dataclass(eq=False)
class Stream:
    viewers: set[Viewer]
    decls: list
    ack_task: asyncio.Task | None = None
    last_seq: int = -1
    received: int = 0  # since the last report
    frames: int = 0  # since the stream started


class VideoRelay:
    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self.streams: dict[str, Stream] = {}
        self.rejected = 0  # samples on a frame key that were not frames
        self._loop: asyncio.AbstractEventLoop | None = None

    async def info(self, mower_id: str, timeout_s: float = 3.0) -> VideoInfo | None:
        """The mower's camera as it describes it, or None when it does not answer."""

        def ask() -> list[bytes]:
            replies = self.session.get(keys.video_info(mower_id), timeout=timeout_s)
            return [r.ok.payload.to_bytes() for r in replies if r.ok is not None]

        for payload in await asyncio.to_thread(ask):
            with contextlib.suppress(ProtocolError):
                return decode(VideoInfo, payload, MAX_INFO_BYTES)
        return None

    def join(self, mower_id: str) -> Viewer:
        """On the event loop: a new viewer of this mower (the first one starts the mower's stream)."""
        self._loop = asyncio.get_running_loop()
        viewer = Viewer(mower_id)
        stream = self.streams.get(mower_id)
        if stream is None:
            stream = Stream(viewers=set(), decls=[])
            self.streams[mower_id] = stream
            sub = self.session.declare_subscriber(
                keys.video_frame(mower_id), lambda s: self._on_frame(mower_id, s)
            )
            ack = self.session.declare_publisher(
                keys.video_ack(mower_id),
                priority=zenoh.Priority.DATA_LOW,
                congestion_control=zenoh.CongestionControl.DROP,
            )
            token = self.session.liveliness().declare_token(keys.video_watch(mower_id))
            stream.decls = [sub, ack, token]
            stream.ack_task = asyncio.create_task(self._report(stream, ack), name=f"video-ack-{mower_id}")
            log.info("video: watching %s", mower_id)
        stream.viewers.add(viewer)
        return viewer

    def leave(self, viewer: Viewer) -> None:
        """On the event loop: the viewer left (the last one stops the mower's stream)."""
        stream = self.streams.get(viewer.mower_id)
        if stream is None:
            return
        stream.viewers.discard(viewer)
        if stream.viewers:
            return
        del self.streams[viewer.mower_id]
        if stream.ack_task is not None:
            stream.ack_task.cancel()
        for d in reversed(stream.decls):
            with contextlib.suppress(Exception):
                d.undeclare()
        log.info("video: nobody watches %s any more", viewer.mower_id)

    def close(self) -> None:
        for stream in list(self.streams.values()):
            for v in list(stream.viewers):
                self.leave(v)

    # -- Zenoh's thread: check, hand over, return ----------------------------------------------------------
    def _on_frame(self, mower_id: str, sample: zenoh.Sample) -> None:
        if len(sample.payload) > MAX_FRAME_BYTES:
            self.rejected += 1  # refused before it is copied
            return
        frame = sample.payload.to_bytes()
        try:
            header = unpack_header(frame)
        except ValueError:
            self.rejected += 1
            return
        loop = self._loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._deliver, mower_id, header.seq, frame)

    # -- the event loop ----------------------------------------------------------------------------------
    def _deliver(self, mower_id: str, seq: int, frame: bytes) -> None:
        stream = self.streams.get(mower_id)
        if stream is None:
            return
        stream.last_seq = seq  # in order: one publisher, one subscriber
        stream.received += 1
        stream.frames += 1
        for v in stream.viewers:
            v.frame = frame
            v.ready.set()

    async def _report(self, stream: Stream, ack: zenoh.Publisher) -> None:
        while True:
            await asyncio.sleep(ACK_PERIOD_S)
            msg = VideoAck(last_seq=stream.last_seq, received=stream.received, t=time.time())
            stream.received = 0
            with contextlib.suppress(Exception):
                ack.put(encode(msg))
