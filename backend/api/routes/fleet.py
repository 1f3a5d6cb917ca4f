"""GET /fleet/stats: the ingest counters of the fleet service (admin), for monitoring and benchmarks."""

from __future__ import annotations

import os
import resource
from typing import Annotated

from fastapi import APIRouter, Depends

from backend.api.deps import Admin, get_fleet
from backend.fleet.service import FleetService

router = APIRouter(prefix="/fleet", tags=["fleet"])


def _percentile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


@router.get("/stats")
def stats(fleet: Annotated[FleetService, Depends(get_fleet)], _admin: Admin) -> dict:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    lat = list(fleet.latency_ms)
    return {
        **fleet.stats,
        "buffered_rows": len(fleet.rows),
        "link_rejected": fleet.link.rejected if fleet.link else 0,
        "link_dropped": fleet.link.dropped if fleet.link else 0,
        "mowers": len(fleet.mowers),
        "online": sum(1 for m in fleet.mowers if fleet.is_online(m)),
        "live_clients": len(fleet.hub.clients),
        "hub_sent": fleet.hub.sent,
        "database_ok": fleet.db_ok,
        "ingest_latency_ms_p50": _percentile(lat, 0.5),
        "ingest_latency_ms_p99": _percentile(lat, 0.99),
        "cpu_seconds": usage.ru_utime + usage.ru_stime,
        "pid": os.getpid(),
        # one of several backends (MOWFLEET_REPLICA_ID): its id, the live replicas, what it owns
        "replica": fleet.replica.describe() if fleet.replica is not None else None,
    }
