"""Answers for the plan, fleet, mission and alert endpoints and the live WebSocket, in the browser.

The page's requests to these endpoints are fulfilled here with the JSON shapes of the REST contract, so
the UI's planning, dispatch and monitoring can be driven step by step: a test decides what the planner
returns, where the mower is, and when a mission changes state or an alert comes in.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from functools import cache
from typing import Any
from urllib.parse import urlsplit

from protocol.geo import LocalFrame
from protocol.plan_format import collection, plan_feature

ROUTES = re.compile(r"/api/v1/(mowers|missions|alerts|plans|fields/\d+/plans)(/|$)")
NOW = "2026-12-13T06:00:00+00:00"


@cache
def _frame(lon0: float, lat0: float) -> LocalFrame:
    return LocalFrame(lon0, lat0)


def lonlat(lon0: float, lat0: float, x: float, y: float) -> list[float]:
    """Local metres east/north of (lon0, lat0) to lon/lat, in the frame the backend and the mower use."""
    return list(_frame(lon0, lat0).to_wgs84(x, y))


def stripe_plan(lon0: float, lat0: float, width_m: float, height_m: float, cut_m: float) -> list[dict]:
    """A plan over a rectangle whose south-west corner is (lon0, lat0): one headland pass, north-south
    swaths joined by U-turns, the last turn done as a reversing manoeuvre, and a transit home."""
    feats: list[dict] = []

    def add(points: list[tuple[float, float]], kind: str, direction: str = "forward", cutting: bool = True):
        feats.append(
            plan_feature(len(feats), kind, direction, cutting, [lonlat(lon0, lat0, x, y) for x, y in points])
        )

    h = cut_m / 2
    add([(h, h), (width_m - h, h), (width_m - h, height_m - h), (h, height_m - h), (h, h)], "headland")
    x, north = 3 * h, True
    while x + cut_m < width_m - 2 * cut_m:
        y0, y1 = (3 * h, height_m - 3 * h) if north else (height_m - 3 * h, 3 * h)
        add([(x, y0), (x, y1)], "swath")
        r = cut_m / 2
        arc = [
            (x + r - r * math.cos(a), y1 + (1 if north else -1) * r * math.sin(a))
            for a in _steps(math.pi, 12)
        ]
        last = x + 2 * cut_m >= width_m - 2 * cut_m
        add(arc[::-1] if last else arc, "turn", "reverse" if last else "forward", cutting=False)
        x, north = x + cut_m, not north
    add([(x, 3 * h), (3 * h, 3 * h)], "transit", cutting=False)
    return feats


def _steps(angle: float, n: int) -> list[float]:
    return [angle * k / n for k in range(n + 1)]


@dataclass
class FleetStub:
    lon0: float
    lat0: float
    mowers: list[dict] = field(default_factory=list)
    plans: dict[int, dict] = field(default_factory=dict)
    missions: dict[int, dict] = field(default_factory=dict)
    alerts: dict[int, dict] = field(default_factory=dict)
    acknowledged: list[int] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    sockets: list[Any] = field(default_factory=list)
    next_id: int = 7
    clock: float = 1_797_000_000.0  # the agent's clock in telemetry (unix seconds)

    def install(self, page) -> None:
        page.route(ROUTES, self._route)
        page.route_web_socket(re.compile(r"/api/v1/live"), self._socket)

    # the live feed ------------------------------------------------------------------------------------

    def _socket(self, ws) -> None:
        self.sockets.append(ws)
        ws.send(json.dumps({"type": "hello", "user": "operator", "role": "operator"}))

    def push(self, message: dict) -> None:
        for ws in self.sockets:
            ws.send(json.dumps(message))

    def telemetry(self, mower_id: str, x: float, y: float, heading_deg: float, **extra) -> None:
        lon, lat = lonlat(self.lon0, self.lat0, x, y)
        t = {"lon": lon, "lat": lat, "heading_deg": heading_deg, "speed_mps": 1.5, "fix_quality": 4, **extra}
        mower = next(m for m in self.mowers if m["id"] == mower_id)
        self.clock += 0.2
        mower["telemetry"] = t = {**(mower["telemetry"] or {}), **t, "t": self.clock}
        self.push({"type": "telemetry", "mower_id": mower_id, "telemetry": t})

    def mission_state(self, mission_id: int, state: str, progress: float, covered: float) -> None:
        m = self.missions[mission_id]
        m.update(
            state=state,
            progress=progress,
            covered_fraction=covered,
            mowed_area_m2=covered * m["field_area_m2"],
        )
        self.push(
            {
                "type": "mission",
                "mission_id": mission_id,
                "mower_id": m["mower_id"],
                "state": state,
                "reason": "",
                "progress": progress,
                "covered_fraction": covered,
            }
        )

    def alert(self, mower_id: str, code: str, message: str) -> int:
        alert_id = len(self.alerts) + 1
        a = {
            "id": alert_id,
            "mower_id": mower_id,
            "mission_id": None,
            "code": code,
            "message": message,
            "at": NOW,
        }
        self.alerts[alert_id] = {**a, "acknowledged_by": None, "acknowledged_at": None}
        self.push({"type": "alert", **a})
        return alert_id

    # REST -----------------------------------------------------------------------------------------------

    def _route(self, route) -> None:
        req = route.request
        path = urlsplit(req.url).path.removeprefix("/api/v1")
        self.requests.append(f"{req.method} {path}")
        body = json.loads(req.post_data) if req.post_data else None
        status, answer = self._answer(req.method, path, body)
        route.fulfill(status=status, content_type="application/json", body=json.dumps(answer))

    def _answer(self, method: str, path: str, body: Any) -> tuple[int, Any]:
        parts = path.strip("/").split("/")
        if parts[0] == "fields" and method == "POST":
            return self._plan(int(parts[1]), body)
        if parts[0] == "fields":
            return 200, [p for p in self.plans.values() if p["field_id"] == int(parts[1])]
        if parts[0] == "plans":
            return (
                (200, self.plans[int(parts[1])])
                if int(parts[1]) in self.plans
                else (404, {"detail": "no plan"})
            )
        if parts[0] == "mowers" and method == "POST":
            mower = next(m for m in self.mowers if m["id"] == parts[1])
            mower["approved"] = True
            return 200, mower
        if parts[0] == "mowers":
            return 200, self.mowers
        if parts[0] == "alerts" and method == "POST":
            self.acknowledged.append(int(parts[1]))
            self.alerts[int(parts[1])].update(acknowledged_by="operator", acknowledged_at=NOW)
            return 200, self.alerts[int(parts[1])]
        if parts[0] == "alerts":
            return 200, [a for a in self.alerts.values() if a["acknowledged_at"] is None]
        return self._mission(method, parts[1:], body)

    def _plan(self, field_id: int, params: dict) -> tuple[int, Any]:
        if params["min_turn_radius_m"] > 50:
            return 422, {
                "detail": "cannot plan this field: the turning radius does not fit between the edges"
            }
        feats = stripe_plan(self.lon0, self.lat0, 200.0, 150.0, params["cut_width_m"])
        stats = {
            "path_length_m": 12_345.6,
            "cutting_length_m": 11_800.2,
            "swaths": sum(f["properties"]["kind"] == "swath" for f in feats),
            "turns": sum(f["properties"]["kind"] == "turn" for f in feats),
            "reversals": 2,
            "est_duration_s": 8_230.0,
            "predicted_missed_fraction": 0.0123,
            "angle_deg": 90.0,
            "unmowed_regions": [
                {
                    "area_m2": 1.4,
                    "reason": "no way in with the turning radius",
                    "at": [self.lon0 + 0.0005, self.lat0 + 0.0004],
                }
            ],
        }
        plan_id = 100 + len(self.plans)
        plan = {
            "id": plan_id,
            "field_id": field_id,
            "params": params,
            "stats": stats,
            "geojson": collection(feats, stats),
            "created_at": NOW,
        }
        self.plans[plan_id] = plan
        return 201, plan

    def _mission(self, method: str, rest: list[str], body: Any) -> tuple[int, Any]:
        if not rest:
            if method == "GET":
                return 200, sorted(self.missions.values(), key=lambda m: -m["id"])
            m = {
                "id": self.next_id,
                "plan_id": body["plan_id"],
                "field_id": self.plans[body["plan_id"]]["field_id"],
                "mower_id": body["mower_id"],
                "state": "pending",
                "reason": "",
                "progress": 0.0,
                "covered_fraction": 0.0,
                "mowed_area_m2": 0.0,
                "field_area_m2": 30_000.0,
                "created_at": NOW,
                "started_at": None,
                "ended_at": None,
                "duration_s": None,
            }
            self.missions[m["id"]] = m
            self.next_id += 1
            return 201, m
        m = self.missions[int(rest[0])]
        if len(rest) == 1:
            return 200, m
        what = rest[1]
        if what == "coverage":
            return 200, self._coverage(m)
        if what == "track":
            line = [lonlat(self.lon0, self.lat0, 3.6, y) for y in (3.6, 140.0)]
            return 200, collection([plan_feature(0, "swath", "forward", True, line)])
        if what == "report":  # as a server without reports answers: the UI shows the mission's own figures
            return 404, {"detail": "Not Found"}
        moves = {"dispatch": "dispatched", "pause": "paused", "resume": "running", "abort": "aborted"}
        m["state"] = moves[what]
        if what == "dispatch":
            m["started_at"] = NOW
        if what == "abort":
            m.update(ended_at="2026-12-13T06:42:30+00:00", duration_s=2_550.0, reason="aborted by operator")
        return 200, m

    def _coverage(self, m: dict) -> dict:
        width = 200.0 * m["covered_fraction"]
        ring = [
            lonlat(self.lon0, self.lat0, x, y)
            for x, y in [(0, 0), (width, 0), (width, 150), (0, 150), (0, 0)]
        ]
        geometry = (
            {"type": "Polygon", "coordinates": [ring]}
            if width > 0
            else {"type": "MultiPolygon", "coordinates": []}
        )
        return {
            "type": "Feature",
            "properties": {"mission_id": m["id"], "covered_fraction": m["covered_fraction"]},
            "geometry": geometry,
        }
