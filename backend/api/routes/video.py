"""WebSocket /mowers/{id}/video: the mower's camera, live (see backend/fleet/video.py for the relay).

The token is checked as for /live (any role may watch) and checked again every second while the socket is
open: a revoked token closes it with 4401. The first message is text, JSON:

- ``{"type": "hello", "mower": ID, "camera": "sim"|"v4l2", "width": W, "height": H, "fps": F}``, then
  binary messages, one per frame: the 24-byte header of protocol/video.py (capture time, sequence, size,
  quality) and the JPEG; or
- ``{"type": "no_video", "reason": "..."}`` when the mower has no camera, its camera would not open, or it
  does not answer; the socket is then closed (code 1000).

The mower streams while at least one socket is open on it, and stops when the last one closes.
"""

from __future__ import annotations

import asyncio
import contextlib
import json

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.api.live_auth import accepted_protocol, close_when_ended
from backend.api.socket_auth import authenticate
from backend.fleet.video import VideoRelay
from protocol.keys import valid_mower_id

router = APIRouter(tags=["live"])
CLOSE_UNKNOWN_MOWER = 4404


def relay_of(app, session) -> VideoRelay:
    """The relay on the fleet link's current session (a new one when the link was opened again)."""
    relay = getattr(app.state, "video_relay", None)
    if relay is None or relay.session is not session:
        relay = app.state.video_relay = VideoRelay(session)
    return relay


async def _no_video(ws: WebSocket, reason: str) -> None:
    await ws.send_text(json.dumps({"type": "no_video", "reason": reason}))
    await ws.close(code=1000, reason=reason[:120])


@router.websocket("/mowers/{mower_id}/video")
async def video(ws: WebSocket, mower_id: str) -> None:
    app = ws.app
    if (who := await authenticate(ws)) is None:
        return
    claims, user = who
    fleet = getattr(app.state, "fleet", None)
    if fleet is None or fleet.link is None:
        await ws.close(code=1013, reason="the fleet link is not running")
        return
    await ws.accept(subprotocol=accepted_protocol(ws))
    if not valid_mower_id(mower_id) or mower_id not in fleet.mowers:
        await ws.close(code=CLOSE_UNKNOWN_MOWER, reason=f"no mower {mower_id!r}"[:120])
        return
    relay = relay_of(app, fleet.link.session)
    info = await relay.info(mower_id)
    if info is None:
        await _no_video(ws, f"mower {mower_id} does not answer: it is offline or its link is too weak")
        return
    if info.camera == "none":
        await _no_video(ws, info.reason or f"mower {mower_id} has no camera")
        return
    hello: dict[str, str | int | float] = {"type": "hello", "mower": mower_id, "camera": info.camera}
    hello |= {"width": info.width, "height": info.height, "fps": info.fps}
    await ws.send_text(json.dumps(hello))
    viewer = relay.join(mower_id)

    async def pump() -> None:
        while True:
            await ws.send_bytes(await viewer.next_frame())

    async def drain() -> None:  # nothing is expected from the browser; a close ends the socket
        while True:
            await ws.receive_text()

    guard = app.state.live_guard
    watched = guard.watch(claims, user.role)
    tasks = [asyncio.create_task(pump()), asyncio.create_task(drain())]
    tasks.append(asyncio.create_task(close_when_ended(ws, watched)))
    try:
        with contextlib.suppress(WebSocketDisconnect):
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        guard.unwatch(watched)
        relay.leave(viewer)
