"""Presence: a mower is online while its liveliness token is held and its telemetry is fresh; live clients
hear of every change."""

from __future__ import annotations

import asyncio
import time

from backend.fleet.live_state import FleetState
from protocol.live import LiveMower

PRESENCE_CHECK_S = 1.0


async def presence_loop(state: FleetState) -> None:
    """Tells live clients when a mower's telemetry goes stale or comes back (its token's own changes are
    told as ingest sees them)."""
    online: dict[str, bool] = {}
    while True:
        await asyncio.sleep(PRESENCE_CHECK_S)
        now = time.time()
        for m in list(state.mowers.values()):
            is_on = m.online(now, state.settings.mower_stale_s)
            if online.get(m.id) != is_on:
                online[m.id] = is_on
                state.hub.publish(LiveMower(mower_id=m.id, online=is_on), m.id)


def token_changed(state: FleetState, mower_id: str, alive: bool) -> None:
    """The mower's liveliness token appeared or went away."""
    m = state.mower(mower_id)
    m.alive = alive
    state.hub.publish(LiveMower(mower_id=m.id, online=alive), m.id)
