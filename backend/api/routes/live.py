"""WebSocket /live: telemetry, mission changes and alerts as they happen.

The token comes in the Sec-WebSocket-Protocol header (``bearer.<token>``) or as ?token= (see
backend/api/live_auth.py); a socket whose token stops being good is closed with code 4401.

Each frame is one JSON message. With ``?batch=1`` a frame may instead hold a JSON array of the messages
that queued up for the client while it was being served (up to MAX_BATCH): fewer, larger frames cost the
server far less per message when a whole fleet is streaming. Such a client gets at most one frame per
FRAME_INTERVAL_S: a message that comes sooner after the last frame waits for the rest of the interval, with
whatever else comes meanwhile (a message after a quiet spell goes at once).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.api.live_auth import accepted_protocol, close_when_ended
from backend.api.socket_auth import authenticate
from backend.fleet.hub import Client, telemetry_message
from protocol.live import LiveHello, encode_live

router = APIRouter(tags=["live"])
MAX_BATCH = 500
# 20 frames a second at most for a batch client: each frame costs the server its own trip through the ASGI
# stack, the WebSocket framing, a compressor flush and a send; at a thousand mowers' telemetry, frames as
# often as ingest turns (about 100 a second) cost more than the messages in them.
FRAME_INTERVAL_S = 0.05


@router.websocket("/live")
async def live(ws: WebSocket) -> None:
    app = ws.app
    if (who := await authenticate(ws)) is None:
        return
    claims, user = who
    fleet = getattr(app.state, "fleet", None)
    if fleet is None:
        await ws.close(code=1013, reason="the fleet link is not running")
        return
    await ws.accept(subprotocol=accepted_protocol(ws))
    client = fleet.hub.connect()
    mowers = ws.query_params.get("mowers")
    if mowers:
        client.mowers = set(mowers.split(","))
    await ws.send_text(encode_live(LiveHello(user=user.username, role=user.role.value)))
    for m in list(fleet.mowers.values()):
        if m.telemetry_json is not None and (client.mowers is None or m.id in client.mowers):
            await ws.send_text(telemetry_message(m.id, m.telemetry_json))

    # from here on the token is checked again every second (a change since the check above included)
    guard = app.state.live_guard
    watched = guard.watch(claims, user.role)
    batch = ws.query_params.get("batch") == "1"
    tasks = [asyncio.create_task(_pump(ws, client, batch)), asyncio.create_task(_listen(ws, client))]
    tasks.append(asyncio.create_task(close_when_ended(ws, watched)))
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    except WebSocketDisconnect:
        pass
    finally:
        for t in tasks:
            t.cancel()
        guard.unwatch(watched)
        fleet.hub.disconnect(client)


async def _pump(ws: WebSocket, client: Client, batch: bool) -> None:
    """The client's queued messages to its socket, one per frame or (batch) what queued up in one, at
    most one frame per FRAME_INTERVAL_S."""
    loop = asyncio.get_running_loop()
    sent_at, q = -math.inf, client.queue
    while True:
        text = await q.get()
        # what comes during the rest of the interval goes in the same frame (a backlog of a full frame
        # goes at once)
        wait = sent_at + FRAME_INTERVAL_S - loop.time()
        if batch and wait > 0 and q.qsize() < MAX_BATCH:
            await asyncio.sleep(wait)
        if client.overflowed:
            await ws.close(code=1013, reason="client too slow; reconnect")
            return
        if batch and not client.queue.empty():
            # what queued up while this client waited goes out in one frame, as a JSON array
            texts = [text]
            while len(texts) < MAX_BATCH and not client.queue.empty():
                texts.append(client.queue.get_nowait())
            text = "[" + ",".join(texts) + "]"
        await ws.send_text(text)
        sent_at = loop.time()


async def _listen(ws: WebSocket, client: Client) -> None:
    """The client may narrow (or widen) the mowers it hears of: ``{"mowers": [...]}``."""
    while True:
        msg = await ws.receive_text()
        with contextlib.suppress(ValueError, TypeError):
            data = json.loads(msg)
            if isinstance(data, dict) and isinstance(data.get("mowers"), list):
                client.mowers = {str(x) for x in data["mowers"]} or None
