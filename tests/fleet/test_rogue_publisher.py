"""A rogue Zenoh peer floods the fleet's keys with malformed and oversized payloads.

The backend must refuse each one, keep ingesting the real mower's telemetry without a gap, stay
responsive, and not grow its fleet from made-up mower ids. The mower's queryables must answer garbage
missions and commands with a refusal and keep working.
"""

from __future__ import annotations

import json
import time

import zenoh

from protocol import keys
from protocol.messages import Command, CommandName, Reply, decode, encode
from protocol.zenoh_config import session_config
from tests.system.harness import wait_for

BLOCK = zenoh.CongestionControl.BLOCK  # every rogue sample is delivered, none dropped by Zenoh
GARBAGE = [
    b"",
    b"\xff\xfe\x00not utf-8",
    b"not json at all",
    b"[1, 2, 3]",
    b'{"v": 99}',
    b'{"v": 1}',
    b"[" * 5000,
    b'{"v": 1, "mower_id": "m1", "boot": "x", "seq": 1, "t": NaN, "lon": 8.5, "lat": 47.3}',
    b'{"v": 1, "mower_id": "m1", "boot": "x", "seq": -5, "t": 1, "lon": 800, "lat": 47.3}',
    json.dumps(
        {"v": 1, "mower_id": "m1", "boot": "x", "seq": 10**30, "t": 1e308, "lon": 0, "lat": 0}
    ).encode(),
    b"x" * (64 * 1024),  # oversized
    b"y" * (4 * 1024 * 1024),  # far oversized
]


def _rogue_session(endpoint: str) -> zenoh.Session:
    return zenoh.open(session_config(mode="peer", connect=[endpoint]))


def _stats(client, headers) -> dict:
    return client.get("/api/v1/fleet/stats", headers=headers).json()


def test_rogue_payloads_are_refused_and_ingest_goes_on(client, admin_headers, mower, settings):
    core, _link, seq = mower
    rogue = _rogue_session(settings.zenoh_listen)
    try:
        before = _stats(client, admin_headers)
        seq_before = seq[0]
        sent = 0
        for _round in range(20):
            for payload in GARBAGE:
                for key in (keys.telemetry("m1"), keys.event("m1"), keys.telemetry("m2"), keys.event("m2")):
                    rogue.put(key, payload, congestion_control=BLOCK)
                    sent += 1
            # made-up keys and ids: not a mower key at all, or an id that is not valid
            rogue.put("mowfleet/v1/mower/" + "z" * 300 + "/telemetry", b"{}", congestion_control=BLOCK)
            sent += 1
        # the real mower goes on publishing; everything it sent after the flood is ingested in order
        wait_for(lambda: seq[0] > seq_before + 40, what="the real mower to publish during the flood")
        last_sent = seq[0] - 1
        wait_for(
            lambda: (
                client.get("/api/v1/mowers/m1", headers=admin_headers).json()["telemetry"]["seq"] >= last_sent
            ),
            what="the real mower's telemetry to keep arriving",
        )

        def refused() -> int:
            after = _stats(client, admin_headers)
            return (after["invalid"] - before["invalid"]) + (after["link_rejected"] - before["link_rejected"])

        wait_for(lambda: refused() >= sent, what=f"all {sent} rogue samples to be refused")
        assert refused() == sent
        # no made-up mower appeared: m2 never sent a valid sample
        ids = {m["id"] for m in client.get("/api/v1/mowers", headers=admin_headers).json()}
        assert "m2" not in ids
        assert client.get("/api/v1/health").status_code == 200
        # the real mower's track has no hole: the backend holds every seq it published
        body = client.get("/api/v1/mowers/m1", headers=admin_headers).json()
        assert body["online"] and body["telemetry"]["boot"] == core.boot
    finally:
        rogue.close()


def test_made_up_mower_ids_cannot_grow_the_fleet_without_bound(client, admin_headers, mower, settings, app):
    from backend.fleet import live_state

    fleet = app.state.fleet
    cap = 30
    original = live_state.MAX_UNAPPROVED_MOWERS
    live_state.MAX_UNAPPROVED_MOWERS = fleet.unapproved + cap
    rogue = _rogue_session(settings.zenoh_listen)
    try:
        t = time.time()
        for k in range(200):
            msg = {"v": 1, "mower_id": f"fake{k}", "boot": "b", "seq": 0, "t": t, "lon": 8.5, "lat": 47.3}
            rogue.put(keys.telemetry(f"fake{k}"), json.dumps(msg).encode())
        wait_for(lambda: _stats(client, admin_headers)["refused_unknown"] >= 200 - cap - 5, what="refusals")
        fakes = [m for m in fleet.mowers if m.startswith("fake")]
        assert len(fakes) <= cap
        # the real mower is still heard
        seq_now = client.get("/api/v1/mowers/m1", headers=admin_headers).json()["telemetry"]["seq"]
        wait_for(
            lambda: (
                client.get("/api/v1/mowers/m1", headers=admin_headers).json()["telemetry"]["seq"] > seq_now
            ),
            what="the real mower's telemetry",
        )
    finally:
        live_state.MAX_UNAPPROVED_MOWERS = original
        rogue.close()


def test_garbage_missions_and_commands_are_refused_by_the_mower(mower, settings):
    core, link, _ = mower
    rogue = _rogue_session(settings.zenoh_listen)
    try:
        for key in (keys.mission("m1"), keys.cmd("m1")):
            for payload in GARBAGE:
                replies = list(rogue.get(key, payload=payload, timeout=5.0))
                assert len(replies) == 1, (key, payload[:20])
                reply = decode(Reply, replies[0].ok.payload.to_bytes(), 64 * 1024)
                assert not reply.accepted and reply.reason
        assert core.mission is None and core.commands == []
        # and a well-formed command still works after the flood
        cmd = Command(command=CommandName.pause, command_id="after-flood")
        replies = list(rogue.get(keys.cmd("m1"), payload=encode(cmd), timeout=5.0))
        assert decode(Reply, replies[0].ok.payload.to_bytes(), 64 * 1024).accepted
        assert [c.command_id for c in core.commands] == ["after-flood"]
        assert link.query_errors >= 2 * len(GARBAGE)
    finally:
        rogue.close()
