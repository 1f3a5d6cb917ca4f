"""Fixtures of the fleet tests: the backend's Zenoh session, a field and plan, and a scripted mower."""

from __future__ import annotations

import threading
import time
import uuid

import pytest

from backend.db.models import PlanRecord
from onboard_agent.link import AgentLink
from protocol.geo import LocalFrame
from protocol.messages import (
    Command,
    CommandName,
    MissionOrder,
    MissionState,
    Reply,
    Status,
    Telemetry,
    plan_hash,
)
from protocol.plan_format import collection, plan_feature
from tests.system.harness import wait_for


@pytest.fixture
def settings(settings):
    """The fleet tests run the backend's Zenoh session (on a free port of 127.0.0.1)."""
    return settings.model_copy(update={"fleet_link": True})


FRAME = LocalFrame(5.0, 45.0)


class ScriptedCore:
    """A mower core that accepts well-formed missions and acknowledges commands."""

    def __init__(self, mower_id: str) -> None:
        self.mower_id = mower_id
        self.boot = uuid.uuid4().hex[:8]
        self.mission: MissionOrder | None = None
        self.state: MissionState | None = None
        self.commands: list[Command] = []
        self.reject_reason = ""

    def on_mission(self, order: MissionOrder) -> Reply:
        if plan_hash(order.plan) != order.plan_hash:
            return Reply(accepted=False, reason="plan hash does not match")
        if self.reject_reason:
            return Reply(accepted=False, reason=self.reject_reason)
        self.mission, self.state = order, MissionState.running
        return Reply(accepted=True)

    def on_command(self, cmd: Command) -> Reply:
        self.commands.append(cmd)
        if cmd.command == CommandName.pause:
            self.state = MissionState.paused
        elif cmd.command == CommandName.resume:
            self.state = MissionState.running
        elif cmd.command == CommandName.abort:
            self.state = MissionState.aborted
        return Reply(accepted=True)

    def status(self) -> Status:
        return Status(
            mower_id=self.mower_id,
            boot=self.boot,
            t=time.time(),
            mission_id=self.mission.mission_id if self.mission else None,
            mission_state=self.state,
        )


def square(size=40.0):
    return [list(p) for p in FRAME.coords_to_wgs84([(0, 0), (size, 0), (size, size), (0, size), (0, 0)])]


def simple_plan():
    feats = []
    for k in range(3):
        x = 1.0 + k * 1.2
        feats.append(plan_feature(k, "swath", "forward", True, [[x, 1.0], [x, 39.0]]))
    return collection(feats, {"predicted_missed_fraction": 0.9})


@pytest.fixture
def fleet_app(client, admin_headers, settings, app):
    endpoint = settings.zenoh_listen
    field = client.post(
        "/api/v1/fields",
        json={"name": "f", "geometry": {"type": "Polygon", "coordinates": [square()]}},
        headers=admin_headers,
    ).json()
    with app.state.session_factory() as db:
        plan = PlanRecord(
            field_id=field["id"],
            params={"cut_width_m": 1.2, "min_turn_radius_m": 2.77},
            stats={"predicted_missed_fraction": 0.9},
            geojson_local=simple_plan(),
            created_by="t",
        )
        db.add(plan)
        db.commit()
        plan_id = plan.id
    return endpoint, plan_id


@pytest.fixture
def mower(fleet_app, client, admin_headers):
    endpoint, _ = fleet_app
    r = client.post("/api/v1/mowers", json={"id": "m1", "name": "Mower 1"}, headers=admin_headers)
    assert r.status_code == 201
    core = ScriptedCore("m1")
    link = AgentLink("m1", endpoint, core)
    link.start()
    stop = threading.Event()
    seq = [0]

    def publish():
        while not stop.is_set():
            m = core.mission
            x, y = 1.0 + 0.0, 1.0 + seq[0] * 0.3
            lon, lat = FRAME.to_wgs84(x, y)
            link.publish_telemetry(
                Telemetry(
                    mower_id="m1",
                    boot=core.boot,
                    seq=seq[0],
                    t=time.time(),
                    lon=lon,
                    lat=lat,
                    x=x,
                    y=y,
                    fix_quality=4,
                    cutting=m is not None and core.state == MissionState.running,
                    mission_id=m.mission_id if m else None,
                    mission_state=core.state,
                    progress=min(1.0, seq[0] / 200),
                )
            )
            seq[0] += 1
            time.sleep(0.05)

    t = threading.Thread(target=publish, daemon=True)
    t.start()
    wait_for(
        lambda: (
            (b := client.get("/api/v1/mowers/m1", headers=admin_headers).json())["online"]
            and b["telemetry"] is not None
        ),
        what="online with telemetry",
    )
    yield core, link, seq
    stop.set()
    t.join()
    link.close()
