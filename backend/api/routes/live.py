"""WebSocket /live: telemetry, mission changes and alerts as they happen.

The token comes in the Sec-WebSocket-Protocol header (``bearer.<token>``) or as ?token= (see
backend/api/live_auth.py); a socket whose token stops being good is closed with code 4401.

Each frame is one JSON message. With ``?batch=1`` a frame may instead hold a JSON array of the messages
that queued up for the client while it was being served (up to MAX_BATCH): fewer, larger frames cost the
server far less per message when a whole fleet is streaming.
"""

from __future__ import annotations

import asyncio
import contextlib
import json

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.api.live_auth import accepted_protocol, close_when_ended
from backend.api.socket_auth import authenticate
from backend.fleet.hub import Client, telemetry_message
from protocol.live import LiveHello, encode_live

router = APIRouter(tags=["live"])
MAX_BATCH = 500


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
    """The client's queued messages to its socket, one per frame or (batch) what queued up in one."""
    while True:
        text = await client.queue.get()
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


async def _listen(ws: WebSocket, client: Client) -> None:
    """The client may narrow (or widen) the mowers it hears of: ``{"mowers": [...]}``."""
    while True:
        msg = await ws.receive_text()
        with contextlib.suppress(ValueError, TypeError):
            data = json.loads(msg)
            if isinstance(data, dict) and isinstance(data.get("mowers"), list):
                client.mowers = {str(x) for x in data["mowers"]} or None
