"""A finished mission's report: time and distance mowing and not mowing (from the stored track), the stops
with their reasons (from the state transitions and alerts), area mowed and missed, area per hour; and the
report as CSV.

Between two consecutive track points of one agent boot the mower is mowing when both points were cutting,
stationary when it moved less than STILL_MPS on average, and otherwise driving without cutting. A step
longer than MAX_STEP_S is a gap in the record (no telemetry was stored), counted apart and not as driving.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from datetime import datetime
from typing import Any, Protocol

from protocol.geo import LocalFrame

STILL_MPS = 0.05
MAX_STEP_S = 30.0
STOP_STATES = ("paused", "aborted", "failed")
ALERT_WINDOW_S = 10.0  # an alert this close before a stop is taken as its cause


class TrackRow(Protocol):
    lon: float
    lat: float
    x: float | None
    y: float | None
    cutting: bool
    at_s: float  # agent clock, unix seconds
    boot: str


class TransitionRow(Protocol):
    at: datetime
    from_state: str
    to_state: str
    by: str
    reason: str


class AlertRow(Protocol):
    at: datetime
    code: str
    message: str


@dataclass
class TrackFigures:
    mowing_time_s: float = 0.0
    mowing_distance_m: float = 0.0
    not_mowing_time_s: float = 0.0
    not_mowing_distance_m: float = 0.0
    stationary_time_s: float = 0.0
    gap_time_s: float = 0.0
    points: int = 0


@dataclass
class Stop:
    at: datetime
    state: str
    by: str
    reason: str
    until: datetime | None = None
    duration_s: float | None = None
    alerts: list[str] = field(default_factory=list)


def track_figures(rows: Sequence[TrackRow], frame: LocalFrame) -> TrackFigures:
    """Time and distance mowing and not mowing between consecutive points of the track (in order)."""
    out = TrackFigures(points=len(rows))
    prev = None
    for r in rows:
        x, y = (r.x, r.y) if r.x is not None and r.y is not None else frame.to_local(r.lon, r.lat)
        cur = (float(x), float(y), bool(r.cutting), float(r.at_s), r.boot)
        if prev is not None and prev[4] == cur[4]:
            dt = cur[3] - prev[3]
            dist = math.dist(prev[:2], cur[:2])
            if dt > MAX_STEP_S:
                out.gap_time_s += dt
            elif dt > 0:
                if prev[2] and cur[2]:
                    out.mowing_time_s += dt
                    out.mowing_distance_m += dist
                else:
                    out.not_mowing_time_s += dt
                    out.not_mowing_distance_m += dist
                    if dist / dt < STILL_MPS:
                        out.stationary_time_s += dt
        prev = cur
    return out


def stops_of(transitions: Sequence[TransitionRow], alerts: Iterable[AlertRow]) -> list[Stop]:
    """Each pause, abort or failure of the mission, how long it lasted, and the alerts raised just before."""
    alerts = sorted(alerts, key=lambda a: a.at)
    stops: list[Stop] = []
    for i, t in enumerate(transitions):
        if t.to_state not in STOP_STATES:
            continue
        stop = Stop(at=t.at, state=t.to_state, by=t.by, reason=t.reason)
        nxt = next((u for u in transitions[i + 1 :] if u.from_state == t.to_state), None)
        if nxt is not None:
            stop.until = nxt.at
            stop.duration_s = (nxt.at - t.at).total_seconds()
        stop.alerts = [
            f"{a.code}: {a.message}" if a.message else a.code
            for a in alerts
            if -ALERT_WINDOW_S <= (a.at - t.at).total_seconds() <= 1.0
        ]
        if not stop.reason and stop.alerts:
            stop.reason = "; ".join(stop.alerts)
        stops.append(stop)
    return stops


class LevelRow(Protocol):
    battery_pct: float | None
    fuel_pct: float | None


def energy_of(rows: Sequence[LevelRow]) -> dict[str, Any] | None:
    """The energy the mission used, from the power model's levels in its stored track: how much of the
    tank and of the battery pack went (in percent: the mower reports levels, not capacities). The battery's
    figure is net: the generator charges it while the engine runs, so it may have gained. None when the
    track holds no levels (points stored before they were kept)."""
    levels = [
        (r.battery_pct, r.fuel_pct) for r in rows if r.battery_pct is not None and r.fuel_pct is not None
    ]
    if not levels:
        return None
    (b0, f0), (b1, f1) = levels[0], levels[-1]
    return {
        "unit": "%",
        "fuel_start_pct": f0,
        "fuel_end_pct": f1,
        "fuel_used_pct": round(f0 - f1, 3),
        "battery_start_pct": b0,
        "battery_end_pct": b1,
        "battery_used_pct": round(b0 - b1, 3),
    }


def build_report(
    mission: Any,
    field_name: str,
    field_area_m2: float,
    mowed_area_m2: float,
    figures: TrackFigures,
    stops: list[Stop],
    alerts: Iterable[AlertRow],
    energy: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The report as a JSON-ready dict; areas in m², times in seconds, distances in metres."""
    duration = (
        (mission.ended_at - mission.started_at).total_seconds()
        if mission.started_at is not None and mission.ended_at is not None
        else None
    )
    mowed = min(mowed_area_m2, field_area_m2)
    return {
        "mission_id": mission.id,
        "state": mission.state,
        "reason": mission.reason,
        "field_name": field_name,
        "mower_id": mission.mower_id,
        "started_at": mission.started_at,
        "ended_at": mission.ended_at,
        "duration_s": duration,
        **{k: v for k, v in asdict(figures).items() if k != "points"},
        "track_points": figures.points,
        "field_area_m2": field_area_m2,
        "mowed_area_m2": mowed,
        "missed_area_m2": max(0.0, field_area_m2 - mowed),
        "covered_fraction": mowed / field_area_m2 if field_area_m2 > 0 else 0.0,
        "area_per_hour_m2": mowed / duration * 3600.0 if duration else None,
        "area_per_mowing_hour_m2": mowed / figures.mowing_time_s * 3600.0 if figures.mowing_time_s else None,
        "energy": energy,
        "stops": [asdict(s) for s in stops],
        "alerts": [{"at": a.at, "code": a.code, "message": a.message} for a in alerts],
    }


CSV_FIGURES = (
    "mission_id",
    "state",
    "field_name",
    "mower_id",
    "started_at",
    "ended_at",
    "duration_s",
    "mowing_time_s",
    "mowing_distance_m",
    "not_mowing_time_s",
    "not_mowing_distance_m",
    "stationary_time_s",
    "gap_time_s",
    "field_area_m2",
    "mowed_area_m2",
    "missed_area_m2",
    "covered_fraction",
    "area_per_hour_m2",
)


ENERGY_FIGURES = (
    "fuel_start_pct",
    "fuel_end_pct",
    "fuel_used_pct",
    "battery_start_pct",
    "battery_end_pct",
    "battery_used_pct",
)


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, datetime):
        return value.isoformat()
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) >= 1 or value == 0 else f"{value:.6f}"
    return str(value)


def report_csv(report: dict[str, Any]) -> str:
    """The report as CSV rows of ``section,name,value,detail``: the figures, then one row per stop."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["section", "name", "value", "detail"])
    for key in CSV_FIGURES:
        w.writerow(["figure", key, _cell(report[key]), ""])
    energy = report.get("energy") or {}
    for key in ENERGY_FIGURES:
        w.writerow(["energy", key, _cell(energy.get(key)), "percent" if key in energy else "not recorded"])
    for s in report["stops"]:
        lasted = f", {s['duration_s']:.0f} s" if s["duration_s"] is not None else ""
        w.writerow(["stop", s["state"], _cell(s["at"]), f"{s['reason']} (by {s['by']}{lasted})"])
    for a in report["alerts"]:
        w.writerow(["alert", a["code"], _cell(a["at"]), a["message"]])
    return buf.getvalue()
