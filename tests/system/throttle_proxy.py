"""A TCP proxy on 127.0.0.1 whose upstream direction (client to target: a mower's frames to the backend) can
be limited to so many bytes a second, as a weak radio link would carry them. asyncio, on a thread of its
own; the other direction goes through as it comes.

Its sockets keep small kernel buffers on the throttled side, so what does not fit through waits at the
sender (where the mower's Zenoh queue drops it) rather than piling up, seconds deep, inside the proxy.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import threading
import time

CHUNK = 4096
BUFFER = 16384  # bytes of kernel buffer on the throttled path's sockets


class ThrottleProxy:
    def __init__(self, target_port: int) -> None:
        self.target_port = target_port
        self.rate: float | None = None  # bytes a second upstream; None: as fast as it comes
        self.upstream_bytes = 0
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._server: asyncio.Server | None = None
        self._thread = threading.Thread(target=self._run, name="throttle-proxy", daemon=True)
        self._thread.start()
        if not self._ready.wait(30):
            raise AssertionError("the throttling proxy did not start")
        assert self._server is not None
        self.port: int = self._server.sockets[0].getsockname()[1]

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        listener = socket.socket()
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, BUFFER)  # inherited by accepted sockets
        listener.bind(("127.0.0.1", 0))
        self._server = self._loop.run_until_complete(
            asyncio.start_server(self._serve, sock=listener, limit=CHUNK)
        )
        self._ready.set()
        self._loop.run_forever()

    async def _serve(self, client_r: asyncio.StreamReader, client_w: asyncio.StreamWriter) -> None:
        try:
            up_r, up_w = await asyncio.open_connection("127.0.0.1", self.target_port, limit=CHUNK)
        except OSError:
            client_w.close()
            return
        up_sock = up_w.get_extra_info("socket")
        if up_sock is not None:
            up_sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, BUFFER)
        await asyncio.gather(
            self._pipe(client_r, up_w, throttled=True),
            self._pipe(up_r, client_w, throttled=False),
            return_exceptions=True,
        )

    async def _pipe(self, src: asyncio.StreamReader, dst: asyncio.StreamWriter, *, throttled: bool) -> None:
        next_at = time.monotonic()
        try:
            while data := await src.read(CHUNK):
                rate = self.rate if throttled else None
                if rate:
                    next_at = max(next_at, time.monotonic()) + len(data) / rate
                    await asyncio.sleep(max(0.0, next_at - time.monotonic()))
                dst.write(data)
                await dst.drain()
                if throttled:
                    self.upstream_bytes += len(data)
        except (OSError, asyncio.IncompleteReadError):
            pass
        finally:
            with contextlib.suppress(OSError, RuntimeError):
                dst.close()

    async def _shutdown(self) -> None:
        if self._server is not None:
            self._server.close()
        tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)

    def close(self) -> None:
        asyncio.run_coroutine_threadsafe(self._shutdown(), self._loop).result(30)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(10)
