"""A WebSocket client of the backend on its own thread (the token in the subprotocol header, as the UI
sends it): each message goes to the given handler; the close code is kept. The video tests and the video
benchmark watch the backend's sockets with it."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable

import websockets
from websockets.typing import Subprotocol


class SocketThread:
    def __init__(self, url: str, token: str, on_message: Callable[[str | bytes], None]) -> None:
        self.url, self.token = url, token
        self.on_message = on_message
        self.close_code: int | None = None
        self.extensions: str | None = None  # the Sec-WebSocket-Extensions the server agreed to (None: none)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self._thread.start()

    async def _run(self) -> None:
        protocols = [Subprotocol("mowfleet.v1"), Subprotocol(f"bearer.{self.token}")]
        async with websockets.connect(self.url, subprotocols=protocols, max_size=None) as ws:
            if ws.response is not None:
                self.extensions = ws.response.headers.get("Sec-WebSocket-Extensions")
            try:
                while not self._stop.is_set():
                    try:
                        msg = await asyncio.wait_for(ws.recv(), timeout=0.2)
                    except TimeoutError:
                        continue
                    self.on_message(msg)
            except websockets.ConnectionClosed:
                pass
            self.close_code = ws.close_code

    def close(self) -> None:
        self._stop.set()
        self._thread.join(10)
