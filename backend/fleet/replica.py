"""One backend among several replicas (``MOWFLEET_REPLICA_ID`` set): leases, hand-overs, control routed to
the owner, and the live feed of the whole fleet on every replica.

- The lease loop (:mod:`backend.fleet.lease`) runs every ``lease_renew_s``; the mowers gained and lost go
  to the fleet service's ``take_over`` and ``hand_over``.
- A mission or command asked of a replica that does not own the mower is sent to the owner over Zenoh
  (``mowfleet/v1/backend/{replica}/control``, a queryable every replica declares) and answered with the
  owner's answer, so one process at a time talks to each mower and its missions are changed in order.
- Mission changes and alerts are written by the owner; it also publishes them on
  ``mowfleet/v1/backend/{replica}/live/{mower}``, and every other replica hands them to its own live
  hub. Telemetry needs no relay: every replica subscribes to all of it. The covered fraction of each
  mission, which only the owner computes, is put every ``COVERAGE_RELAY_S`` (when it changed) on
  ``mowfleet/v1/backend/{replica}/coverage``; the others add it to the mower's live telemetry messages.

The heartbeat and the ``server/alive`` token the mowers watch are each replica's own (the fleet link
declares them whether it owns mowers or not): any live replica keeps every mower's link up.
See docs/ARCHITECTURE.md, "Scaling out".
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import threading
import time
from collections import deque
from collections.abc import Awaitable, Callable
from typing import TYPE_CHECKING, Any

import zenoh
from sqlalchemy import select, text

from backend.config import Settings
from backend.db.models import MissionRecord, MowerRecord
from backend.fleet.errors import ChangingHands, FleetError, LinkDown, NoAnswer, NotFound, from_kind, kind_name
from backend.fleet.lease import LeaseManager
from protocol import keys
from protocol.messages import CommandName, Event, Reply
from protocol.mission_states import ON_MOWER

if TYPE_CHECKING:
    from backend.fleet.service import FleetService

log = logging.getLogger("mowfleet.replica")

BACKEND_PREFIX = f"{keys.PREFIX}/backend"
MAX_CONTROL_BYTES = 64 * 1024
MAX_MISSING = 50_000  # sequence numbers awaited per mower at a take-over, as in ingest
HEARD_EVENTS = 64  # events kept per mower another replica owns
TAKE_OVER_CHUNK = 1000  # mowers whose stored state is read in one statement
COVERAGE_RELAY_S = 0.5  # how often the owner relays its missions' covered fractions (those that changed)
MAX_COVERAGE_BYTES = 4 * 1024 * 1024
# the seqs stored of each (mower, boot) after its last snapshot's seq (PostgreSQL: replicas need it)
_STORED_AFTER = text(
    "SELECT t.mower_id, t.seq FROM track_points t "
    "JOIN unnest(CAST(:ids AS text[]), CAST(:boots AS text[]), CAST(:bases AS int[])) "
    "AS w(mower_id, boot, base) "
    "ON t.mower_id = w.mower_id AND t.boot = w.boot AND t.seq > w.base"
)


def control_key(replica_id: str) -> str:
    return f"{BACKEND_PREFIX}/{replica_id}/control"


def coverage_key(replica_id: str) -> str:
    return f"{BACKEND_PREFIX}/{replica_id}/coverage"


def live_key(replica_id: str, mower_id: str | None) -> str:
    return f"{BACKEND_PREFIX}/{replica_id}/live/{mower_id or '_'}"


def valid_replica_id(replica_id: str) -> bool:
    """A replica id is one key chunk, like a mower id."""
    return keys.valid_mower_id(replica_id)


def replica_problems(settings: Settings) -> list[str]:
    """Why these settings cannot run as a replica (empty: they can, or they are a single backend)."""
    if not settings.replica_id:
        return []
    if not valid_replica_id(settings.replica_id):
        return [f"MOWFLEET_REPLICA_ID {settings.replica_id[:64]!r} must be letters, digits, '-', '_' or '.'"]
    if not settings.resolved_database_url().startswith("postgresql"):
        return ["MOWFLEET_REPLICA_ID needs a PostgreSQL database (MOWFLEET_DATABASE_URL): replicas share it"]
    if not 0 < settings.lease_renew_s < settings.lease_ttl_s:
        return [
            f"MOWFLEET_LEASE_RENEW_S ({settings.lease_renew_s:g}) must be shorter than "
            f"MOWFLEET_LEASE_TTL_S ({settings.lease_ttl_s:g})"
        ]
    return []


class Replica:
    def __init__(self, service: FleetService, lease: LeaseManager) -> None:
        self.service = service
        self.lease = lease
        self.id = lease.replica_id
        self._decls: list[Any] = []
        self._tasks: list[asyncio.Task] = []
        self._threads: list[threading.Thread] = []
        self._session: zenoh.Session | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._takeovers: set[asyncio.Task] = set()
        # events of mowers another replica owns, as heard lately (time.monotonic(), event): what a mower
        # raised while it changed hands is applied by its new owner
        self._heard: dict[str, deque[tuple[float, Event]]] = {}
        self._heard_s = lease.ttl_s + 2 * lease.renew_s + 1.0
        self._taking_over = asyncio.Lock()
        self._relayed: dict[int, float] = {}  # mission id -> covered fraction last relayed
        self.taken_over = 0  # mowers gained since start (a share at start, then other replicas' ones)
        self.handed_over = 0

    # -- life cycle --------------------------------------------------------------------------------------
    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        link = self.service.link
        assert link is not None
        session = link.session
        self._session = session
        self._decls.append(session.declare_subscriber(f"{BACKEND_PREFIX}/*/live/*", self._on_live))
        self._decls.append(session.declare_subscriber(f"{BACKEND_PREFIX}/*/coverage", self._on_coverage))
        queryable = session.declare_queryable(control_key(self.id))
        self._decls.append(queryable)
        t = threading.Thread(target=self._serve, args=(queryable,), name="replica-control", daemon=True)
        t.start()
        self._threads.append(t)
        await self._tick()  # own a share of the fleet before the first sample is taken in
        self._hand_over(set(self.service.mowers) - self.lease.owned())
        self._tasks.append(asyncio.create_task(self._lease_loop(), name="lease"))
        self._tasks.append(asyncio.create_task(self._coverage_loop(), name="coverage-relay"))

    async def stop(self) -> None:
        for t in [*self._tasks, *self._takeovers]:
            t.cancel()
        for t in [*self._tasks, *self._takeovers]:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        self._tasks = []

    async def release(self) -> None:
        """After the last flush at a clean stop: the leases go back at once, and the publishers."""
        await asyncio.to_thread(self.lease.release_all)
        self._session = None
        for d in reversed(self._decls):
            with contextlib.suppress(Exception):
                d.undeclare()
        self._decls = []

    def describe(self) -> dict[str, Any]:
        """For GET /fleet/stats: this replica, the live ones, and the mowers it owns and took over."""
        return {
            "id": self.id,
            "replicas": list(self.lease.replicas),
            "owned": len(self.lease.owned()),
            "taken_over": self.taken_over,
            "handed_over": self.handed_over,
        }

    # -- leases ------------------------------------------------------------------------------------------
    async def _lease_loop(self) -> None:
        while True:
            await asyncio.sleep(self.lease.renew_s)
            try:
                await self._tick()
            except Exception:
                log.exception("lease tick failed")

    async def _tick(self) -> None:
        change = await asyncio.to_thread(self.lease.tick, list(self.service.mowers))
        if change.lost:
            log.info("replica %s hands over %d mowers: %s", self.id, len(change.lost), sorted(change.lost))
            self.handed_over += len(change.lost)
            self._hand_over(change.lost)
        if change.gained:
            log.info(
                "replica %s takes over %d mowers: %s", self.id, len(change.gained), sorted(change.gained)
            )
            self.taken_over += len(change.gained)
            task = asyncio.create_task(self._take_over(change.gained), name="take-over")
            self._takeovers.add(task)
            task.add_done_callback(self._took_over)

    def heard(self, ev: Event) -> None:
        """An event of a mower this replica does not own (the event loop)."""
        now = time.monotonic()
        kept = self._heard.setdefault(ev.mower_id, deque(maxlen=HEARD_EVENTS))
        while kept and now - kept[0][0] > self._heard_s:
            kept.popleft()
        kept.append((now, ev))

    def _took_over(self, task: asyncio.Task) -> None:
        self._takeovers.discard(task)
        if not task.cancelled() and task.exception() is not None:
            log.error("taking mowers over failed", exc_info=task.exception())

    def _hand_over(self, lost: set[str]) -> None:
        """Mowers another replica owns now: their missions are its to follow, their gaps its to fill."""
        svc = self.service
        active = svc.state.active
        for mission_id, am in list(active.items()):
            if am.mower_id in lost:
                del active[mission_id]
                self._relayed.pop(mission_id, None)
                m = svc.mowers.get(am.mower_id)
                if m is not None:  # shown as it stood until the new owner relays it
                    m.covered = (mission_id, am.coverage.fraction)
        for mower_id in lost:
            m = svc.mowers.get(mower_id)
            if m is not None:
                m.missing = set()  # a gap filling under way stops after its current question
                m.dirty = False

    async def _take_over(self, gained: set[str]) -> None:
        """Mowers this replica owns now: where their tracks stand in the database, their open missions (with
        the coverage stored so far), then each mower's own word through reconciliation, which also asks
        it for every sample the database lacks (the replay). Runs beside the lease loop (never holding up
        a renewal), one take-over at a time."""
        svc = self.service
        async with self._taking_over, svc._state_lock:
            gained = gained & self.lease.owned()  # what was handed on again meanwhile is not ours to fill
            stored = await asyncio.to_thread(self._stored_state, gained)
            for mower_id, (boot, base, have) in stored.items():
                m = svc.state.mower(mower_id)
                m.boot = boot
                top = max([m.seen_max, base, *have])
                m.missing = set(range(base + 1, min(top + 1, base + 1 + MAX_MISSING))) - have
                m.seen_max = top
                m.contiguous = min(m.missing) - 1 if m.missing else top
                m.last_kept = None
            # what the mowers raised while nobody owned them, in order, before their status is asked for
            # (an alert its previous owner stored already is not stored again)
            now = time.monotonic()
            for mower_id in sorted(gained):
                for at, ev in self._heard.pop(mower_id, ()):
                    if now - at <= self._heard_s:
                        try:
                            await asyncio.to_thread(svc.reconciler.apply_event, ev)
                        except Exception:
                            log.exception("applying event %s of %s at a take-over failed", ev.code, mower_id)
        for mower_id in gained:
            heard = svc.mowers.get(mower_id)
            if heard is not None and heard.alive:
                svc.spawn(svc.reconcile(mower_id))

    def _stored_state(self, mower_ids: set[str]) -> dict[str, tuple[str | None, int, set[int]]]:
        """Per mower: the boot it is on (as heard, else as stored), the seq up to which its track of that
        boot is complete (its last snapshot) and the seqs stored after it, in a few statements for the
        lot; its open missions are activated on the way."""
        svc = self.service
        out: dict[str, tuple[str | None, int, set[int]]] = {}
        ids = sorted(mower_ids)
        with svc.state.sf() as db:
            for i in range(0, len(ids), TAKE_OVER_CHUNK):
                chunk = ids[i : i + TAKE_OVER_CHUNK]
                records = {r.id: r for r in db.scalars(select(MowerRecord).where(MowerRecord.id.in_(chunk)))}
                wanted: list[tuple[str, str, int]] = []
                for mower_id in chunk:
                    record, live = records.get(mower_id), svc.mowers.get(mower_id)
                    boot = live.boot if live is not None and live.boot else (record.boot if record else None)
                    base = record.last_seq if record is not None and record.boot == boot else -1
                    out[mower_id] = (boot, base, set())
                    if boot is not None:
                        wanted.append((mower_id, boot, base))
                if wanted:
                    rows = db.execute(
                        _STORED_AFTER,
                        {
                            "ids": [w[0] for w in wanted],
                            "boots": [w[1] for w in wanted],
                            "bases": [w[2] for w in wanted],
                        },
                    )
                    for mower_id, seq in rows:
                        out[mower_id][2].add(seq)
                for mission in db.scalars(
                    select(MissionRecord).where(
                        MissionRecord.mower_id.in_(chunk), MissionRecord.state.in_(ON_MOWER)
                    )
                ):
                    if mission.id not in svc.state.active:
                        svc.missions.activate(db, mission)
        return out

    # -- live feed of the other replicas -----------------------------------------------------------------
    def publish(self, text: str, mower_id: str | None) -> None:
        """A mission change or alert this replica wrote, for the other replicas' live clients (any thread
        but a Zenoh callback)."""
        session = self._session
        if session is not None:
            try:
                session.put(live_key(self.id, mower_id), text.encode())
            except Exception as exc:  # closing
                log.debug("live message not relayed: %s", exc)

    async def _coverage_loop(self) -> None:
        while True:
            await asyncio.sleep(COVERAGE_RELAY_S)
            try:
                self.relay_coverage()
            except Exception:
                log.exception("relaying coverage failed")

    def relay_coverage(self) -> None:
        """The covered fractions of this replica's missions that changed since they were last relayed."""
        session = self._session
        if session is None:
            return
        mine = self.lease.owned()
        changed: dict[str, list[float]] = {}
        active = self.service.state.active
        for mission_id, am in active.items():
            fraction = am.coverage.fraction
            if am.mower_id in mine and self._relayed.get(mission_id) != fraction:
                changed[am.mower_id] = [mission_id, fraction]
                self._relayed[mission_id] = fraction
        for mission_id in [k for k in self._relayed if k not in active]:
            del self._relayed[mission_id]
        if changed:
            try:
                session.put(coverage_key(self.id), json.dumps(changed).encode())
            except Exception as exc:  # closing
                log.debug("coverage not relayed: %s", exc)

    def _on_coverage(self, sample: zenoh.Sample) -> None:  # a Zenoh thread: parse, hand over, return
        parts = str(sample.key_expr).split("/")
        payload = sample.payload.to_bytes()
        if len(parts) != 5 or parts[3] == self.id or self._loop is None or len(payload) > MAX_COVERAGE_BYTES:
            return
        try:
            data = json.loads(payload)
            covered = {
                str(mower_id): (int(v[0]), float(v[1]))
                for mower_id, v in data.items()
                if isinstance(v, list) and len(v) == 2
            }
        except (ValueError, TypeError, AttributeError):
            log.warning("a malformed coverage relay from replica %s", parts[3][:64])
            return
        self._loop.call_soon_threadsafe(self._apply_coverage, covered)

    def _apply_coverage(self, covered: dict[str, tuple[int, float]]) -> None:
        """Relayed fractions of mowers another replica owns (the event loop)."""
        mine = self.lease.owned()
        mowers = self.service.mowers
        for mower_id, value in covered.items():
            m = mowers.get(mower_id)
            if m is not None and mower_id not in mine:
                m.covered = value

    def _on_live(self, sample: zenoh.Sample) -> None:  # a Zenoh thread: hand over and return
        parts = str(sample.key_expr).split("/")
        if len(parts) != 6 or parts[3] == self.id or self._loop is None:
            return
        mower_id = None if parts[5] == "_" else parts[5]
        text = sample.payload.to_bytes().decode(errors="replace")
        self._loop.call_soon_threadsafe(self.service.hub.publish_text, text, mower_id)

    # -- control routed to the owner ---------------------------------------------------------------------
    async def route(self, mower_id: str, request: dict[str, Any], timeout_s: float) -> Reply | None:
        """None when this replica owns the mower (do it here); else the owner's answer to `request`, or
        FleetError of the owner's kind and with its message."""
        owner = await asyncio.to_thread(self.lease.owner_of, mower_id)
        if owner == self.id:
            await self.sync_approval(mower_id)
            return None
        if owner is None:
            raise ChangingHands(
                f"mower {mower_id} is changing hands between backend replicas; try again in a few seconds",
            )
        link = self.service.link
        if link is None:
            raise LinkDown("the fleet link is not running")
        answers = await asyncio.to_thread(
            link.query, control_key(owner), json.dumps(request).encode(), timeout_s
        )
        if not answers:
            raise NoAnswer(f"backend replica {owner}, which controls mower {mower_id}, did not answer")
        answer = json.loads(answers[0])
        if not answer.get("ok"):
            raise from_kind(str(answer.get("kind", "")), str(answer.get("message", "")))
        return (
            Reply.model_validate(answer["reply"]) if answer.get("reply") is not None else Reply(accepted=True)
        )

    async def route_mission(self, mission_id: int, request: dict[str, Any]) -> bool:
        """True when another replica owns the mission's mower and did what was asked (its errors raised as
        FleetError); False when this replica is to do it."""

        def mower_of() -> str:
            with self.service.state.sf() as db:
                mission = db.get(MissionRecord, mission_id)
                if mission is None:
                    raise NotFound(f"no mission with id {mission_id}")
                return mission.mower_id

        mower_id = await asyncio.to_thread(mower_of)
        s = self.service.settings
        timeout = s.dispatch_attempts * s.dispatch_timeout_s + s.command_timeout_s + 5
        request = {**request, "mission_id": mission_id, "mower_id": mower_id}
        return await self.route(mower_id, request, timeout) is not None

    async def route_command(
        self, mower_id: str, name: CommandName, user: str, mission_id: int | None, params: dict[str, Any]
    ) -> Reply | None:
        """The owner's reply to a mower command when another replica owns the mower; None: do it here."""
        request: dict[str, Any] = {"op": "command", "mower_id": mower_id, "name": name.value}
        request |= {"user": user, "mission_id": mission_id, "params": params}
        return await self.route(mower_id, request, self.service.settings.command_timeout_s + 5)

    async def sync_approval(self, mower_id: str) -> None:
        """The mower's approval as stored (an admin may have approved it through another replica)."""

        def stored() -> bool | None:
            with self.service.state.sf() as db:
                record = db.get(MowerRecord, mower_id)
                return None if record is None else record.approved

        approved = await asyncio.to_thread(stored)
        if approved is not None and mower_id in self.service.mowers:
            self.service.set_approved(mower_id, approved)

    def _serve(self, queryable: Any) -> None:
        """Control requests from the other replicas, each on a thread of its own (a dispatch waits for the
        mower), run on the event loop."""
        while True:
            try:
                query = queryable.recv()
            except Exception:
                return  # undeclared
            threading.Thread(target=self._answer, args=(query,), daemon=True).start()

    def _answer(self, query: Any) -> None:
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            if len(payload) > MAX_CONTROL_BYTES or self._loop is None:
                return
            future = asyncio.run_coroutine_threadsafe(self._run(json.loads(payload)), self._loop)
            answer = future.result()
            query.reply(query.key_expr, json.dumps(answer).encode())
        except Exception:
            log.exception("answering a control request failed")
        finally:
            query.drop()

    async def _run(self, request: dict[str, Any]) -> dict[str, Any]:
        ops: dict[str, Callable[[], Awaitable[Reply | None]]] = {
            "dispatch": lambda: self.service.dispatch(request["mission_id"], request["user"], relayed=True),
            "mission_command": lambda: self.service.mission_command(
                request["mission_id"], CommandName(request["name"]), request["user"], relayed=True
            ),
            "command": lambda: self.service.command(
                request["mower_id"],
                CommandName(request["name"]),
                request["user"],
                request.get("mission_id"),
                relayed=True,
                **request.get("params", {}),
            ),
        }
        mower_id = request.get("mower_id")
        if isinstance(mower_id, str):
            await self.sync_approval(mower_id)
        op = ops.get(str(request.get("op")))
        if op is None:
            message = f"unknown control request {request.get('op')!r}"
            return {"ok": False, "kind": "BadAnswer", "message": message}
        try:
            reply = await op()
        except FleetError as exc:
            return {"ok": False, "kind": kind_name(exc), "message": exc.message}
        return {"ok": True, "reply": reply.model_dump(mode="json") if reply is not None else None}
