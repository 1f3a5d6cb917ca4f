"""The live hub: fans telemetry, mission changes and alerts out to WebSocket clients."""

from __future__ import annotations

import asyncio
import json
from dataclasses import dataclass, field
from typing import Any

CLIENT_QUEUE = 50_000


@dataclass(eq=False)
class Client:
    queue: asyncio.Queue[str] = field(default_factory=lambda: asyncio.Queue(CLIENT_QUEUE))
    mowers: set[str] | None = None  # None: every mower
    overflowed: bool = False


def telemetry_message(mower_id: str, telemetry_json: str, covered_fraction: float | None = None) -> str:
    """The live message of one telemetry sample, around its JSON as pydantic wrote it (not parsed again)."""
    covered = f',"covered_fraction":{covered_fraction!r}' if covered_fraction is not None else ""
    return f'{{"type":"telemetry","mower_id":{json.dumps(mower_id)},"telemetry":{telemetry_json}{covered}}}'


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

    def publish(self, message: dict[str, Any], mower_id: str | None = None) -> None:
        """Called on the event loop. A client too slow to keep up is marked and dropped by its sender."""
        if self.clients:
            self.publish_text(json.dumps(message, separators=(",", ":")), mower_id)

    def publish_text(self, text: str, mower_id: str | None = None) -> None:
        """publish() of a message already serialised to JSON."""
        for c in self.clients:
            if c.overflowed or (mower_id is not None and c.mowers is not None and mower_id not in c.mowers):
                continue
            try:
                c.queue.put_nowait(text)
                self.sent += 1
            except asyncio.QueueFull:
                c.overflowed = True
