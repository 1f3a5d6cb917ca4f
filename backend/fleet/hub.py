"""The live hub: fans telemetry, mission changes and alerts out to WebSocket clients.

The messages are those of :mod:`protocol.live`; telemetry is written around the sample's JSON as it came
(:func:`telemetry_message`), the other messages are encoded from their models.

Telemetry comes in batches (what one turn of ingest took from the link): each client gets the batch's
messages in one call, with one wake-up of its sender, not one per message.
"""

from __future__ import annotations

import asyncio
import json
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

from protocol.live import LiveMessage, encode_live

CLIENT_QUEUE = 50_000


class MessageQueue:
    """A client's queue of JSON texts (asyncio.Queue's get/get_nowait/empty/put_nowait for one sender),
    that also takes a batch at once. Past `maxsize` texts, putting raises asyncio.QueueFull."""

    def __init__(self, maxsize: int = CLIENT_QUEUE) -> None:
        self.maxsize = maxsize
        self._items: deque[str] = deque()
        self._waiter: asyncio.Future[None] | None = None

    def qsize(self) -> int:
        return len(self._items)

    def empty(self) -> bool:
        return not self._items

    def put_nowait(self, text: str) -> None:
        self.put_many((text,))

    def put_many(self, texts: Iterable[str]) -> None:
        items = self._items
        before = len(items)
        items.extend(texts)
        if len(items) > self.maxsize:
            while len(items) > before:
                items.pop()
            raise asyncio.QueueFull
        if len(items) > before and self._waiter is not None and not self._waiter.done():
            self._waiter.set_result(None)

    def get_nowait(self) -> str:
        if not self._items:
            raise asyncio.QueueEmpty
        return self._items.popleft()

    async def get(self) -> str:
        while not self._items:
            self._waiter = asyncio.get_running_loop().create_future()
            try:
                await self._waiter
            finally:
                self._waiter = None
        return self._items.popleft()


@dataclass(eq=False)
class Client:
    queue: MessageQueue = field(default_factory=MessageQueue)
    mowers: set[str] | None = None  # None: every mower
    overflowed: bool = False


def telemetry_message(mower_id: str, telemetry_json: str, covered_fraction: float | None = None) -> str:
    """The live message of one telemetry sample, around its JSON as encoded (not parsed again)."""
    return telemetry_prefix(mower_id) + telemetry_json + telemetry_suffix(covered_fraction)


def telemetry_prefix(mower_id: str) -> str:
    return f'{{"type":"telemetry","mower_id":{json.dumps(mower_id)},"telemetry":'


def telemetry_suffix(covered_fraction: float | None) -> str:
    return f',"covered_fraction":{covered_fraction!r}}}' if covered_fraction is not None else "}"


class LiveHub:
    def __init__(self) -> None:
        self.clients: set[Client] = set()
        self.sent = 0

    def connect(self) -> Client:
        c = Client()
        self.clients.add(c)
        return c

    def disconnect(self, client: Client) -> None:
        self.clients.discard(client)

    def publish(self, message: LiveMessage, mower_id: str | None = None) -> None:
        """Called on the event loop. A client too slow to keep up is marked and dropped by its sender."""
        if self.clients:
            self.publish_text(encode_live(message), mower_id)

    def publish_text(self, text: str, mower_id: str | None = None) -> None:
        """publish() of a message already serialised to JSON."""
        self.publish_batch([(text, mower_id)])

    def publish_batch(self, messages: list[tuple[str, str | None]]) -> None:
        """Many messages already serialised to JSON, each (text, mower id or None), in order."""
        if not messages:
            return
        everything: list[str] | None = None
        for c in self.clients:
            if c.overflowed:
                continue
            if c.mowers is None:
                if everything is None:
                    everything = [text for text, _ in messages]
                texts = everything
            else:
                wanted = c.mowers
                texts = [text for text, mid in messages if mid is None or mid in wanted]
            try:
                c.queue.put_many(texts)
                self.sent += len(texts)
            except asyncio.QueueFull:
                c.overflowed = True
