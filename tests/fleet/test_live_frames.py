"""A batch client of /live (what the map UI is) gets every message in order, in frames of at most
MAX_BATCH, whether messages come one at a time or as a backlog larger than a frame."""

from __future__ import annotations

import json

from backend.api.routes.live import MAX_BATCH


def _messages(ws, n: int) -> tuple[list[int], list[int]]:
    """The next n messages' numbers, and the size of each frame they came in."""
    got: list[int] = []
    frames: list[int] = []
    while len(got) < n:
        frame = json.loads(ws.receive_text())
        batch = frame if isinstance(frame, list) else [frame]
        frames.append(len(batch))
        got += [m["n"] for m in batch]
    return got, frames


def test_a_batch_client_gets_every_message_in_order_in_bounded_frames(client, admin_headers, app):
    token = admin_headers["Authorization"].removeprefix("Bearer ")
    hub = app.state.fleet.hub
    with client.websocket_connect(f"/api/v1/live?batch=1&token={token}") as ws:
        assert ws.receive_json()["type"] == "hello"

        def publish(first: int, count: int) -> None:  # on the event loop, as ingest does
            texts = [json.dumps({"type": "alert", "n": i}) for i in range(first, first + count)]
            hub.publish_batch([(text, None) for text in texts])

        for i in range(3):  # one at a time, each soon after the last frame
            ws.portal.call(publish, i, 1)
        got, _ = _messages(ws, 3)
        assert got == [0, 1, 2]
        backlog = 2 * MAX_BATCH + 7
        ws.portal.call(publish, 3, backlog)
        got, frames = _messages(ws, backlog)
        assert got == list(range(3, 3 + backlog))
        assert max(frames) <= MAX_BATCH
