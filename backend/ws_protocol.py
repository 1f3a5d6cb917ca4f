"""The server's WebSocket protocol: uvicorn's own (websockets' sans-I/O implementation), with the
permessage-deflate compression done at zlib level 1 instead of the default level 6.

A live client of a whole fleet gets every telemetry message (about 600 bytes of JSON each, 5000 a second
for a thousand mowers). At level 6, compressing them cost the backend about 2.5 µs of CPU per message and
client, a tenth of its whole budget per sample; level 1 costs a third of that, and the stream stays a
few percent of its raw size (bench/bench_fleet_ingest.py measures both sides).

The camera sockets (``/api/v1/mowers/{id}/video``) are not compressed at all: their frames are JPEGs,
which deflate cannot shrink, so compressing them would only cost the event loop time per frame (and the
browser as much to inflate). The relay passes each frame's bytes through untouched.
"""

from __future__ import annotations

import logging
import re
from typing import Any

from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol
from websockets.extensions.permessage_deflate import ServerPerMessageDeflateFactory
from websockets.http11 import Request
from websockets.server import ServerProtocol

DEFLATE_LEVEL = 1
UNCOMPRESSED_PATHS = re.compile(r"^/api/v1/mowers/[^/?]+/video(\?|$)")


class LiveSocketProtocol(WebSocketsSansIOProtocol):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if self.config.ws_per_message_deflate:  # as uvicorn sets it up, but for the level
            deflate = ServerPerMessageDeflateFactory(
                server_max_window_bits=12,
                client_max_window_bits=12,
                compress_settings={"memLevel": 5, "level": DEFLATE_LEVEL},
            )
            self.conn = ServerProtocol(
                extensions=[deflate],
                max_size=self.config.ws_max_size,
                logger=logging.getLogger("uvicorn.error"),
            )

    def handle_connect(self, event: Request) -> None:
        if UNCOMPRESSED_PATHS.match(event.path):
            self.conn.available_extensions = []  # negotiated in the handshake: none for camera frames
        super().handle_connect(event)
