"""The backend's one Zenoh session: presence, telemetry and events in; missions and commands out.

Telemetry, the bulk of the traffic, waits in a Zenoh ring channel (in Rust, no Python per sample until it
is taken) and the fleet service takes it in batches on the event loop. Events and presence go through
callbacks on Zenoh's threads, which only put the raw sample on a queue and return (never block, never call
Zenoh from a callback); the fleet service drains that queue on the event loop too.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from dataclasses import dataclass

import zenoh

from protocol import keys
from protocol.messages import MAX_EVENT_BYTES, MAX_TELEMETRY_BYTES, Heartbeat, encode
from protocol.zenoh_config import TlsFiles, endpoints, session_config

log = logging.getLogger("mowfleet.link")

HEARTBEAT_PERIOD_S = 0.5
# Samples waiting for the fleet service; past this many (20 s of a thousand mowers at 5 Hz) events are
# dropped and counted, and telemetry drops its oldest, which comes back later through the mowers' replay.
MAX_INBOX = 100_000
MAX_KEY_CACHE = 20_000  # telemetry keys whose mower id is known (made-up ids must not grow it for ever)
MAX_PAYLOAD = {"event": MAX_EVENT_BYTES}


@dataclass(frozen=True)
class Incoming:
    kind: str  # "telemetry" | "event" | "alive" | "gone"
    mower_id: str
    payload: bytes
    received: float  # time.time() when Zenoh handed it over


class FleetLink:
    def __init__(
        self,
        mode: str,
        listen: str,
        connect: str,
        user: str = "",
        password: str = "",
        tls: TlsFiles | None = None,
    ) -> None:
        self.inbox: queue.SimpleQueue[Incoming] = queue.SimpleQueue()
        self.rejected = 0  # samples on our keys with no valid mower id, or too large to be one of ours
        self.dropped = 0  # samples dropped because the fleet service fell behind by MAX_INBOX
        self._closing = threading.Event()
        cfg = session_config(
            mode,
            listen=[listen] if mode == "peer" and listen else [],
            connect=endpoints(connect),
            user=user,
            password=password,
            tls=tls,
        )
        self.session = zenoh.open(cfg)
        self._ids: dict[str, str | None] = {}  # telemetry key -> mower id (None: not a valid one)
        self._decls: list = []
        self._decls.append(self.session.liveliness().declare_token(keys.SERVER_ALIVE))
        self._telemetry = self.session.declare_subscriber(
            keys.ALL_TELEMETRY, zenoh.handlers.RingChannel(MAX_INBOX)
        )
        self._decls.append(self._telemetry)
        self._decls.append(self.session.declare_subscriber(keys.ALL_EVENTS, self._on_event))
        self._decls.append(
            self.session.liveliness().declare_subscriber(keys.ALL_ALIVE, self._on_alive, history=True)
        )
        self._heartbeat_pub = self.session.declare_publisher(
            keys.SERVER_HEARTBEAT, congestion_control=zenoh.CongestionControl.DROP
        )
        self._decls.append(self._heartbeat_pub)
        self._hb_thread = threading.Thread(target=self._heartbeat_loop, name="zenoh-heartbeat", daemon=True)
        self._hb_thread.start()

    # -- callbacks (Zenoh threads): hand over and return ------------------------------------------------
    def _put(self, kind: str, sample: zenoh.Sample) -> None:
        mower_id = keys.mower_id_of(str(sample.key_expr))
        if mower_id is None:
            self.rejected += 1
            return
        payload = b""
        if kind in MAX_PAYLOAD:
            if len(sample.payload) > MAX_PAYLOAD[kind]:
                self.rejected += 1  # refused before it is copied
                return
            payload = sample.payload.to_bytes()
        if self.inbox.qsize() >= MAX_INBOX:
            self.dropped += 1
            return
        self.inbox.put(Incoming(kind, mower_id, payload, time.time()))

    # -- telemetry (the event loop): taken in batches ----------------------------------------------------
    def take_telemetry(self, limit: int) -> list[tuple[str, bytes]]:
        """Up to `limit` waiting telemetry samples as (mower id, payload), oldest first; samples on a key
        with no valid mower id, or too large to be one of ours, are counted in `rejected` instead."""
        out: list[tuple[str, bytes]] = []
        recv, ids = self._telemetry.try_recv, self._ids
        for _ in range(limit):
            sample = recv()
            if sample is None:
                break
            key = str(sample.key_expr)
            mower_id = ids.get(key, "")
            if mower_id == "":
                if len(ids) >= MAX_KEY_CACHE:
                    ids.clear()
                mower_id = ids[key] = keys.mower_id_of(key)
            payload = sample.payload
            if mower_id is None or len(payload) > MAX_TELEMETRY_BYTES:
                self.rejected += 1
                continue
            out.append((mower_id, payload.to_bytes()))
        return out

    def _on_event(self, sample: zenoh.Sample) -> None:
        self._put("event", sample)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        self._put("alive" if sample.kind == zenoh.SampleKind.PUT else "gone", sample)

    def _heartbeat_loop(self) -> None:
        while not self._closing.wait(HEARTBEAT_PERIOD_S):
            try:
                self._heartbeat_pub.put(encode(Heartbeat(t=time.time())))
            except Exception:  # session closing
                return

    # -- outgoing (call from a worker thread, not the event loop) ---------------------------------------
    def query(self, key: str, payload: bytes, timeout_s: float) -> list[bytes]:
        """Sends a query and returns the payloads of the ok replies (an empty list: nobody answered)."""
        out = []
        # no consolidation: a replay answers in several replies on the same key, and all of them count
        replies = self.session.get(
            key, payload=payload, timeout=timeout_s, consolidation=zenoh.ConsolidationMode.NONE
        )
        for reply in replies:
            if reply.ok is not None:
                out.append(reply.ok.payload.to_bytes())
            elif reply.err is not None:
                log.warning("error reply on %s: %s", key, reply.err.payload.to_bytes()[:200])
        return out

    def alive_mowers(self, timeout_s: float = 1.0) -> list[str]:
        ids = []
        for reply in self.session.liveliness().get(keys.ALL_ALIVE, timeout=timeout_s):
            if reply.ok is not None:
                mid = keys.mower_id_of(str(reply.ok.key_expr))
                if mid:
                    ids.append(mid)
        return ids

    def close(self) -> None:
        self._closing.set()
        self._hb_thread.join(timeout=2)
        for d in reversed(self._decls):
            with contextlib.suppress(Exception):
                d.undeclare()
        self.session.close()
