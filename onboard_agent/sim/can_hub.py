"""A CAN bus shared by separate processes over TCP on 127.0.0.1, speaking the socketcand protocol.

Where SocketCAN's ``vcan`` is not available (a kernel without the module, a container), the simulator rig's
devices and the agent under test still share a bus: each opens python-can's ``socketcand`` interface
(``socketcand:CHANNEL@127.0.0.1:PORT``, :mod:`onboard_agent.canbus`) to this hub, and every frame one client
sends reaches every other client on the same channel, as on a wire. A sender does not hear its own frames
(SocketCAN's default), and frames are delivered in the order the hub received them.

The part of socketcand's ASCII protocol spoken (its raw mode, what python-can uses)::

    hub:    < hi >
    client: < open can0 >            hub: < ok >
    client: < rawmode >              hub: < ok >
    client: < send 123 3 11 22 33 >  (hex id, hex length, hex bytes)
    hub:    < frame 123 1718000000.123456 112233 >   (to the others on can0)

An unknown or malformed command is answered ``< error ... >``; a client that stops reading is dropped.

python-can reads each handshake answer with a single ``recv`` and expects exactly ``< ok >``: a frame in
the same read would fail its handshake. So frames for a new client are held for ``join_delay_s`` after its
``rawmode`` answer, then delivered, none lost (a real socketcand likewise receives from the moment the
client's raw socket is bound).
"""

from __future__ import annotations

import contextlib
import logging
import socket
import threading
import time

log = logging.getLogger("mower.can_hub")

MAX_LINE = 256
"""No socketcand command is longer; a client sending more without a ``>`` is not speaking the protocol."""


class _Client:
    def __init__(self, sock: socket.socket, name: str) -> None:
        self.sock = sock
        self.name = name
        self.channel: str | None = None
        self.joined = False
        self.pending: list[bytes] = []
        self.lock = threading.Lock()
        self.alive = True

    def send(self, text: str) -> None:
        with self.lock:
            self._sendall(text.encode("ascii"))

    def deliver(self, frame: bytes) -> None:
        with self.lock:
            if self.joined:
                self._sendall(frame)
            else:
                self.pending.append(frame)

    def join(self) -> None:
        with self.lock:
            self.joined = True
            pending, self.pending = b"".join(self.pending), []
            if pending:
                self._sendall(pending)

    def _sendall(self, data: bytes) -> None:
        if not self.alive:
            return
        try:
            self.sock.sendall(data)
        except OSError:
            self.alive = False


class CanHub:
    """The hub: ``with CanHub(port=0) as hub:`` serves on ``127.0.0.1:hub.port`` until closed."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, join_delay_s: float = 0.5) -> None:
        self.join_delay_s = join_delay_s
        self._server = socket.create_server((host, port))
        self.host, self.port = host, self._server.getsockname()[1]
        self._clients: list[_Client] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.frames = 0

    def channel(self, name: str) -> str:
        """The channel string a python-can client opens to reach bus ``name`` on this hub."""
        return f"socketcand:{name}@{self.host}:{self.port}"

    def __enter__(self) -> CanHub:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        self._spawn(self._accept, "can-hub-accept")

    def close(self) -> None:
        self._stop.set()
        self._server.close()
        with self._lock:
            clients = list(self._clients)
        for c in clients:
            with contextlib.suppress(OSError):
                c.sock.shutdown(socket.SHUT_RDWR)
            c.sock.close()
        for t in self._threads:
            t.join(timeout=2.0)

    def _spawn(self, target, name: str, *args) -> None:
        t = threading.Thread(target=target, args=args, name=name, daemon=True)
        t.start()
        self._threads.append(t)

    def _accept(self) -> None:
        self._server.settimeout(0.2)
        while not self._stop.is_set():
            try:
                sock, peer = self._server.accept()
            except (TimeoutError, OSError):
                continue
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client = _Client(sock, f"{peer[0]}:{peer[1]}")
            with self._lock:
                self._clients.append(client)
            self._spawn(self._serve, f"can-hub-{client.name}", client)

    def _serve(self, client: _Client) -> None:
        client.send("< hi >")
        buffer = b""
        try:
            while not self._stop.is_set() and client.alive:
                data = client.sock.recv(4096)
                if not data:
                    break
                buffer += data
                while b">" in buffer:
                    command, _, buffer = buffer.partition(b">")
                    self._command(client, command.decode("ascii", errors="replace").strip())
                if len(buffer) > MAX_LINE:
                    log.warning("can hub: %s sends no socketcand commands: dropped", client.name)
                    break
        except OSError:
            pass
        finally:
            client.alive = False
            with self._lock:
                self._clients.remove(client)
            client.sock.close()

    def _command(self, client: _Client, text: str) -> None:
        """One ``< ... >`` command (``text`` without the closing ``>``)."""
        words = text.lstrip("<").split()
        if not words:
            return
        verb = words[0]
        if verb == "open" and len(words) == 2 and client.channel is None:
            client.channel = words[1]
            client.send("< ok >")
        elif verb == "rawmode" and client.channel is not None and not client.joined:
            client.send("< ok >")
            timer = threading.Timer(self.join_delay_s, client.join)
            timer.daemon = True
            timer.start()
        elif verb == "echo":
            client.send("< echo >")
        elif verb == "send" and client.channel is not None:
            frame = _frame(words[1:])
            if frame is None:
                client.send(f"< error malformed send: {text[:80]} >")
                return
            self._broadcast(client, frame)
        else:
            client.send(f"< error unknown or out-of-order command: {text[:80]} >")

    def _broadcast(self, sender: _Client, frame: bytes) -> None:
        with self._lock:
            self.frames += 1
            others = [c for c in self._clients if c is not sender and c.channel == sender.channel]
            # under the hub's lock: every client sees the frames in the same order
            for c in others:
                c.deliver(frame)


def _frame(args: list[str]) -> bytes | None:
    """``send ID DLC B0 B1 ...`` (hex) as the ``< frame ID SECS.USECS DATA >`` the others receive."""
    try:
        can_id, dlc = int(args[0], 16), int(args[1], 16)
        data = bytes(int(b, 16) for b in args[2:])
    except (IndexError, ValueError):
        return None
    extended = len(args[0]) > 3
    if dlc != len(data) or dlc > 8 or can_id >= (1 << 29 if extended else 1 << 11):
        return None
    ident = f"{can_id:08X}" if extended else f"{can_id:03X}"
    return f"< frame {ident} {time.time():.6f} {data.hex().upper()} >".encode("ascii")
