"""The video relay: mowers' camera frames to the browsers that watch them, over the backend's Zenoh session.

A mower streams only while the backend holds ``mowfleet/v1/server/video-watch/{id}`` (a liveliness
token): the relay declares it, with a subscriber on the mower's ``.../video/frame``, when the first viewer
of that mower joins, and undeclares both when the last one leaves.

Frames are not decoded, and no Python runs on Zenoh's threads for them: the subscriber hands them to a
small ring inside Zenoh (RingChannel, the oldest dropped when it is full), so the thread that reads a
mower's link never waits for the GIL behind a video frame, and that mower's telemetry on the same link
never waits behind it either. Every POLL_S the event loop takes what the ring holds, checks each header,
counts the frames and keeps the newest as each viewer's next frame (a slow viewer skips frames instead of
queueing stale ones). A frame the ring dropped counts as lost in the receive report, as it should: the
backend did not keep up.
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
POLL_S = 0.01  # how often the event loop takes the frames waiting in a stream's ring
RING_FRAMES = 8  # frames a stream's ring holds (at 10 fps and POLL_S, one or two are ever there)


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
    tasks: list[asyncio.Task] = field(default_factory=list)
    last_seq: int = -1
    received: int = 0  # since the last report
    frames: int = 0  # since the stream started


class VideoRelay:
    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self.streams: dict[str, Stream] = {}
        self.rejected = 0  # samples on a frame key that were not frames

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
        viewer = Viewer(mower_id)
        stream = self.streams.get(mower_id)
        if stream is None:
            stream = Stream(viewers=set(), decls=[])
            self.streams[mower_id] = stream
            sub = self.session.declare_subscriber(
                keys.video_frame(mower_id), zenoh.handlers.RingChannel(RING_FRAMES)
            )
            ack = self.session.declare_publisher(
                keys.video_ack(mower_id),
                priority=zenoh.Priority.DATA_LOW,
                congestion_control=zenoh.CongestionControl.DROP,
            )
            token = self.session.liveliness().declare_token(keys.video_watch(mower_id))
            stream.decls = [sub, ack, token]
            stream.tasks = [
                asyncio.create_task(self._take(stream, sub), name=f"video-{mower_id}"),
                asyncio.create_task(self._report(stream, ack), name=f"video-ack-{mower_id}"),
            ]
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
        for task in stream.tasks:
            task.cancel()
        for d in reversed(stream.decls):
            with contextlib.suppress(Exception):
                d.undeclare()
        log.info("video: nobody watches %s any more", viewer.mower_id)

    def close(self) -> None:
        for stream in list(self.streams.values()):
            for v in list(stream.viewers):
                self.leave(v)

    # -- the event loop ----------------------------------------------------------------------------------
    async def _take(self, stream: Stream, sub: zenoh.Subscriber) -> None:
        while True:
            await asyncio.sleep(POLL_S)
            newest: bytes | None = None
            while (sample := sub.try_recv()) is not None:
                if len(sample.payload) > MAX_FRAME_BYTES:
                    self.rejected += 1  # refused before it is copied
                    continue
                frame = sample.payload.to_bytes()
                try:
                    header = unpack_header(frame)
                except ValueError:
                    self.rejected += 1
                    continue
                stream.last_seq = header.seq  # in order: one publisher, one subscriber
                stream.received += 1
                stream.frames += 1
                newest = frame
            if newest is not None:
                for v in stream.viewers:
                    v.frame = newest
                    v.ready.set()

    async def _report(self, stream: Stream, ack: zenoh.Publisher) -> None:
        while True:
            await asyncio.sleep(ACK_PERIOD_S)
            msg = VideoAck(last_seq=stream.last_seq, received=stream.received, t=time.time())
            stream.received = 0
            with contextlib.suppress(Exception):
                ack.put(encode(msg))
