"""The agent's remote monitoring link over Zenoh: presence, telemetry and events up; missions, commands down.

- a liveliness token ``mowfleet/v1/mower/{id}/alive`` while the session is up;
- telemetry on ``.../telemetry`` at the GPS rate; every sample is also kept in a bounded ring so that what
  was published while the link was down can be replayed (queryable ``.../replay``) and tracks have no gaps;
- events on ``.../event`` (reliable); while the link is down they wait in an outbox and go out in order
  when it is back;
- queryables ``.../mission``, ``.../cmd``, ``.../status`` answered by the agent core.

Queries are taken from Zenoh's FIFO channels by our own thread (never inside a Zenoh callback); the link is
"up" while the backend's heartbeat keeps arriving.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Protocol

import zenoh
from pydantic import BaseModel

from protocol import keys
from protocol.messages import (
    MAX_COMMAND_BYTES,
    MAX_MISSION_BYTES,
    Command,
    Event,
    MissionOrder,
    ProtocolError,
    ReplayRequest,
    Reply,
    Status,
    Telemetry,
    decode,
    encode,
)
from protocol.zenoh_config import TlsFiles, endpoints, session_config

log = logging.getLogger("mower.link")
SEND_BUFFER_BYTES = 32768  # the link's TCP send buffer (see _open)

REPLAY_CHUNK = 250  # samples per reply


class AgentCore(Protocol):
    """What the link needs from the agent (answers must be quick: they run on the link's thread)."""

    def on_mission(self, order: MissionOrder) -> Reply: ...

    def on_command(self, cmd: Command) -> Reply: ...

    def status(self) -> Status: ...


class AgentLink:
    def __init__(
        self,
        mower_id: str,
        endpoint: str,
        core: AgentCore,
        user: str = "",
        password: str = "",
        ring_size: int = 9000,  # 30 min at 5 Hz
        clock: Callable[[], float] = time.time,
        extra: dict[str, Callable[[bytes], BaseModel]] | None = None,
        tls: TlsFiles | None = None,
        on_open: list[Callable[[zenoh.Session], list]] | None = None,
    ) -> None:
        self.tls = tls
        # more users of the session (the camera's streamer): each declares what it needs when the session
        # opens and returns the declarations, undeclared when the link closes
        self.on_open = on_open or []
        if not keys.valid_mower_id(mower_id):
            raise ValueError(f"invalid mower id {mower_id!r}")
        self.mower_id = mower_id
        self.endpoint = endpoint
        self.core = core
        self.user, self.password = user, password
        self.clock = clock
        self.ring: deque[Telemetry] = deque(maxlen=ring_size)
        self.outbox: deque[Event] = deque(maxlen=10_000)
        self.last_heartbeat: float | None = None
        self.session: zenoh.Session | None = None
        self._decls: list = []
        self._tel_pub: zenoh.Publisher | None = None
        self._ev_pub: zenoh.Publisher | None = None
        self._lock = threading.Lock()
        self._outbox_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.query_errors = 0
        self.extra = extra or {}  # more queryables under the mower's prefix: leaf -> handler(payload)

    # -- life cycle --------------------------------------------------------------------------------------
    def start(self) -> None:
        t = threading.Thread(target=self._connect_loop, name="link-connect", daemon=True)
        t.start()
        self._threads.append(t)

    def _connect_loop(self) -> None:
        delay = 0.2
        while not self._stop.is_set():
            try:
                self._open()
                return
            except Exception as exc:
                log.info("link: cannot reach %s yet (%s); retrying", self.endpoint, exc)
                self._stop.wait(delay)
                delay = min(delay * 2, 2.0)

    def _open(self) -> None:
        cfg = session_config(
            "client", connect=endpoints(self.endpoint), user=self.user, password=self.password, tls=self.tls
        )
        # on a weak radio link what does not fit waits in Zenoh's queues, which send by priority (telemetry
        # and events before camera frames, which are dropped there when their queue is full), rather than in
        # a deep kernel buffer, first come first served, seconds long
        cfg.insert_json5("transport/link/tcp/so_sndbuf", str(SEND_BUFFER_BYTES))
        # everything goes over the link, as on the mower's radio, also when a simulated mower shares the
        # backend's machine (Zenoh would otherwise pass large messages, camera frames, through shared memory)
        cfg.insert_json5("transport/shared_memory/enabled", "false")
        session = zenoh.open(cfg)
        mid = self.mower_id
        decls = [
            session.liveliness().declare_token(keys.alive(mid)),
            session.declare_subscriber(keys.SERVER_HEARTBEAT, self._on_heartbeat),
        ]
        tel = session.declare_publisher(keys.telemetry(mid), congestion_control=zenoh.CongestionControl.DROP)
        ev = session.declare_publisher(
            keys.event(mid),
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        decls += [tel, ev, ev.declare_matching_listener(self._on_matching)]
        handlers = {
            keys.mission(mid): self._answer_mission,
            keys.cmd(mid): self._answer_command,
            keys.status(mid): self._answer_status,
            keys.replay(mid): self._answer_replay,
        }
        for leaf, fn in self.extra.items():
            handlers[f"{keys.PREFIX}/mower/{mid}/{leaf}"] = self._extra_handler(fn)
        for hook in self.on_open:
            decls += hook(session)
        for key, handler in handlers.items():
            q = session.declare_queryable(key)
            decls.append(q)
            t = threading.Thread(
                target=self._serve, args=(q, handler), name=f"link-{key.rsplit('/', 1)[1]}", daemon=True
            )
            t.start()
            self._threads.append(t)
        with self._lock:
            self.session, self._decls, self._tel_pub, self._ev_pub = session, decls, tel, ev
        log.info("link: session open to %s", self.endpoint)
        # what waited (an alert raised at start) goes as soon as the backend's subscriber is matched: the
        # matching listener may have fired before the publisher was kept above, so try now too
        threading.Thread(target=self._flush_outbox, daemon=True).start()

    def _on_matching(self, status) -> None:
        """The backend's event subscriber is known to this session (again): what waited goes out."""
        if status.matching:
            threading.Thread(target=self._flush_outbox, daemon=True).start()

    def close(self) -> None:
        self._stop.set()
        with self._lock:
            session, decls = self.session, self._decls
            self.session, self._decls, self._tel_pub, self._ev_pub = None, [], None, None
        for d in reversed(decls):
            with contextlib.suppress(Exception):
                d.undeclare()
        if session is not None:
            session.close()

    # -- link state --------------------------------------------------------------------------------------
    def _on_heartbeat(self, _sample: zenoh.Sample) -> None:
        was_up = self.up()
        self.last_heartbeat = self.clock()
        if not was_up:
            threading.Thread(target=self._flush_outbox, daemon=True).start()

    def link_age(self) -> float:
        """Seconds since the backend was last heard (infinite before the first time)."""
        return float("inf") if self.last_heartbeat is None else self.clock() - self.last_heartbeat

    def up(self, timeout_s: float = 1.5) -> bool:
        return self.link_age() <= timeout_s

    # -- up ----------------------------------------------------------------------------------------------
    def publish_telemetry(self, t: Telemetry) -> None:
        self.ring.append(t)
        if self.outbox and self.up():
            # an event still waiting (its subscriber was not matched when it was raised) goes with the
            # next sample rather than with the next event, which an idle mower may never raise
            self._flush_outbox()
        pub = self._tel_pub
        if pub is not None:
            try:
                pub.put(encode(t))
            except Exception as exc:  # session closing underneath us: the ring keeps the sample
                log.debug("telemetry not sent: %s", exc)

    def publish_event(self, e: Event) -> None:
        """Events go out in order: behind whatever waits in the outbox."""
        self.outbox.append(e)
        if self.up() and self._ev_pub is not None:
            self._flush_outbox()

    def _send_event(self, e: Event) -> bool:
        pub = self._ev_pub
        if pub is None:
            return False
        try:
            # zenoh's stub types matching_status as a bool; the binding returns a MatchingStatus
            if not pub.matching_status.matching:  # type: ignore[attr-defined]
                # nobody would get it yet (the backend's subscriber is not known to this session):
                # it waits, and goes when the subscriber is matched
                return False
            pub.put(encode(e))
            return True
        except Exception:
            return False

    def _flush_outbox(self) -> None:
        """Sends what waited, in order; one flusher at a time (the heartbeat and the main loop both flush)."""
        with self._outbox_lock:
            while self.outbox:
                if not self._send_event(self.outbox[0]):
                    return
                self.outbox.popleft()

    # -- down: queries on our own threads ----------------------------------------------------------------
    def _serve(self, queryable, handler) -> None:
        while not self._stop.is_set():
            try:
                query = queryable.recv()
            except Exception:
                return  # undeclared
            if handler != self._answer_replay:
                self.last_heartbeat = self.clock()  # a query from the backend: the link is up
            try:
                for payload in handler(query):
                    query.reply(query.key_expr, payload)
            except Exception:
                self.query_errors += 1
                log.exception("answering %s failed", query.key_expr)
            finally:
                query.drop()

    def _extra_handler(self, fn: Callable[[bytes], BaseModel]):
        def handler(query):
            yield encode(fn(self._payload(query)))

        return handler

    @staticmethod
    def _payload(query) -> bytes:
        return query.payload.to_bytes() if query.payload is not None else b""

    def _answer_mission(self, query):
        try:
            order = decode(MissionOrder, self._payload(query), MAX_MISSION_BYTES)
        except ProtocolError as exc:
            self.query_errors += 1
            yield encode(Reply(accepted=False, reason=str(exc)))
            return
        yield encode(self.core.on_mission(order))

    def _answer_command(self, query):
        try:
            cmd = decode(Command, self._payload(query), MAX_COMMAND_BYTES)
        except ProtocolError as exc:
            self.query_errors += 1
            yield encode(Reply(accepted=False, reason=str(exc)))
            return
        yield encode(self.core.on_command(cmd))

    def _answer_status(self, _query):
        st = self.core.status()
        st.last_telemetry_seq = self.ring[-1].seq if self.ring else -1
        yield encode(st)

    def _answer_replay(self, query):
        try:
            req = decode(ReplayRequest, self._payload(query), MAX_COMMAND_BYTES)
        except ProtocolError:
            self.query_errors += 1
            return
        wanted = [t for t in list(self.ring) if t.boot == req.boot and req.first_seq <= t.seq <= req.last_seq]
        for i in range(0, len(wanted), REPLAY_CHUNK):
            chunk = wanted[i : i + REPLAY_CHUNK]
            yield b"\n".join(encode(t.model_copy(update={"replayed": True})) for t in chunk)
        if not wanted:
            yield b""
