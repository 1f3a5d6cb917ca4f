"""What the backend knows of each mower and each mission on a mower right now, shared by the parts of the
fleet service (docs/ARCHITECTURE.md, "Where each concern lives")."""

from __future__ import annotations

import asyncio
import json
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings
from backend.fleet.coverage import CoverageGrid
from backend.fleet.errors import Conflict, LinkDown, NotFound, Offline
from backend.fleet.hub import LiveHub, telemetry_prefix
from backend.fleet.link import FleetLink
from backend.fleet.profile_questions import PROFILE_RETRY_S
from protocol.live import LiveMessage, encode_live

if TYPE_CHECKING:
    from backend.fleet.replica import Replica

MAX_UNAPPROVED_MOWERS = 5_000  # ids heard but not approved; samples from further new ids are refused


@dataclass
class MowerLive:
    id: str
    approved: bool = False
    alive: bool = False
    last_seen: float = 0.0  # time.time() of the newest telemetry
    telemetry_json: str | None = None  # the newest telemetry as JSON, as live clients get it
    telemetry_t: float = 0.0  # its agent time
    boot: str | None = None
    seen_max: int = -1
    contiguous: int = -1  # every seq up to here was received
    missing: set[int] = field(default_factory=set)
    last_kept: tuple[float, float, float] | None = None  # x-or-lon, y-or-lat, t of the last kept track point
    replaying: bool = False
    dirty: bool = False  # telemetry not yet written to the database
    snapshot_due: float = 0.0  # time.monotonic() when its telemetry is next written (0: not yet scheduled)
    prefix: str = ""  # its live telemetry messages up to the telemetry's JSON
    profile_boot: str | None = None  # the agent boot whose vehicle profile is stored
    profile_next: float = -math.inf  # time.monotonic() from which its status may be asked again
    profile_wait: float = PROFILE_RETRY_S  # how long after the next question the one after it may come
    profile_asking: bool = False  # a status query for its profile is on its way
    home: tuple[float, float] | None = None  # lon, lat of the home its status announces (--home)
    # (mission id, covered fraction) of its mission as its owner last relayed it: a mower another replica
    # owns (that replica keeps the coverage; this one only shows it)
    covered: tuple[int, float] | None = None
    _telemetry: dict[str, Any] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.prefix = telemetry_prefix(self.id)

    @property
    def telemetry(self) -> dict[str, Any] | None:
        """The newest telemetry as a dict, parsed when first asked for (most samples never are)."""
        if self._telemetry is None and self.telemetry_json is not None:
            self._telemetry = json.loads(self.telemetry_json)
        return self._telemetry

    def set_telemetry(self, text: str, t: float) -> None:
        self.telemetry_json, self.telemetry_t, self._telemetry = text, t, None

    def online(self, now: float, stale_s: float) -> bool:
        return self.alive and (self.telemetry_json is None or now - self.last_seen <= stale_s)

    def new_boot(self, boot: str) -> None:
        """The agent restarted: its sequence numbers start over, and it may bring a new vehicle profile."""
        self.boot, self.seen_max, self.contiguous, self.missing = boot, -1, -1, set()
        self.profile_next, self.profile_wait = -math.inf, PROFILE_RETRY_S


@dataclass
class ActiveMission:
    id: int
    mower_id: str
    coverage: CoverageGrid
    progress: float = 0.0
    segment: int = 0
    dirty: bool = False


class FleetState:
    """The mowers heard of, the missions on a mower, the counters, and the link and loop they live on."""

    def __init__(self, settings: Settings, session_factory: sessionmaker[Session], hub: LiveHub) -> None:
        self.settings = settings
        self.sf = session_factory
        self.hub = hub
        self.link: FleetLink | None = None  # open between the service's start() and stop()
        self.loop: asyncio.AbstractEventLoop | None = None  # the loop the service runs on, from start()
        self.mowers: dict[str, MowerLive] = {}
        self.active: dict[int, ActiveMission] = {}
        self.unapproved = 0  # mowers heard of that no admin approved
        self.new_mowers: list[str] = []  # mower ids heard for the first time, not yet written
        self.stats = {"received": 0, "ingested": 0, "duplicates": 0, "invalid": 0, "replayed": 0, "stored": 0}
        self.stats["refused_unknown"] = 0
        self.stats["dropped"] = 0  # track points dropped because the buffer was full
        self.stats["live_only"] = 0  # samples of mowers another replica owns: for the live feed only
        self.latency_ms: deque[float] = deque(maxlen=100_000)
        # one of several replicas (settings.replica_id): it stores and controls only the mowers it leases
        self.replica: Replica | None = None

    def mine(self) -> frozenset[str] | None:
        """The mowers this backend stores and controls now: None for every one (a single backend)."""
        return None if self.replica is None else self.replica.lease.owned()

    def owns(self, mower_id: str) -> bool:
        mine = self.mine()
        return mine is None or mower_id in mine

    def mower(self, mower_id: str) -> MowerLive:
        """The mower's live state, made (and noted as new and unapproved) when it is first heard of."""
        m = self.mowers.get(mower_id)
        if m is None:
            m = self.mowers[mower_id] = MowerLive(id=mower_id)
            self.unapproved += 1
            self.new_mowers.append(mower_id)
        return m

    def refuses(self, mower_id: str) -> bool:
        """True (and counted) for a mower not heard of before when too many unapproved ones are known
        already: a flood of made-up ids must not grow the fleet without bound."""
        if mower_id not in self.mowers and self.unapproved >= MAX_UNAPPROVED_MOWERS:
            self.stats["refused_unknown"] += 1
            return True
        return False

    def admit(self, mower_id: str) -> MowerLive | None:
        """The mower a sample comes from, or None when it `refuses` it."""
        return None if self.refuses(mower_id) else self.mower(mower_id)

    def is_online(self, mower_id: str) -> bool:
        m = self.mowers.get(mower_id)
        return m is not None and m.online(time.time(), self.settings.mower_stale_s)

    def require_commandable(self, mower_id: str) -> None:
        """NotFound, Conflict (not approved) or Offline when nothing can be sent to the mower now."""
        m = self.mowers.get(mower_id)
        if m is None:
            raise NotFound(f"no mower {mower_id}")
        if not m.approved:
            raise Conflict(f"mower {mower_id} is not approved")
        if not self.is_online(mower_id):
            raise Offline(f"mower {mower_id} is offline; the command was not sent")

    def set_approved(self, mower_id: str, approved: bool) -> None:
        m = self.mower(mower_id)
        self.unapproved += int(m.approved) - int(approved)
        m.approved = approved

    def running_link(self) -> FleetLink:
        """The Zenoh link, open between start() and stop() (dispatch and commands run only then)."""
        if self.link is None:
            raise LinkDown("the fleet link is not running")
        return self.link

    def publish_threadsafe(self, msg: LiveMessage, mower_id: str | None) -> None:
        """Hands a hub message to the event loop (callers may run on worker threads), and to the other
        replicas' live clients."""
        assert self.loop is not None, "the fleet service is not started"
        self.loop.call_soon_threadsafe(self.hub.publish, msg, mower_id)
        if self.replica is not None:
            self.replica.publish(encode_live(msg), mower_id)
