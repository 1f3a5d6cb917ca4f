"""Turning a simulated run into the figures printed by ``mower-agent simulate`` and the driven track GeoJSON.

Cross-track statistics are against the true cutter centre, excluding the first ``settle_s`` seconds after the
start and after every cusp (the vehicle is still accelerating from standstill there). The headline figures
(``cross_track_*``, per direction too) are over the cutting work passes, swaths and headland passes; cutting
line changes (the planner's S-shifts are cutting turns) get their own ``cross_track_turn_*``: an S-shift that
starts right at a cusp cannot be followed exactly by a cutter that trails the rear axle (reverse), so their
errors are of another kind and size and are reported beside, not mixed in. So are the cleanup stage's short
passes into corners and wedges (``cross_track_cleanup_*``), driven in from a turn and backed out before the
tracker settles.

The missed fraction is the share of the field not covered by the cutter (``cut_width`` wide) while cutting,
turns included; the field is, in this order: the one given, the plan's top-level ``field``, or the buffered
union of the planned cutting segments.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from shapely.geometry.base import BaseGeometry

from onboard_agent.plan import Plan
from onboard_agent.sim.metrics import cutting_runs, error_stats, missed_fraction, mowed_area, planned_area
from onboard_agent.sim.runner import SimRun
from protocol.plan_format import Direction, PlanCollection, PlanFeature, collection, plan_feature

WORK_KINDS = ("swath", "headland")
CLEANUP = ("cleanup",)  # the cleanup stage's passes, whatever their kind


def stats_mask(run: SimRun, plan: Plan, settle_s: float, kinds: tuple[str, ...] = WORK_KINDS) -> np.ndarray:
    """Samples that count: cutting, of one of ``kinds``, settled after a cusp, under autonomy."""
    seg = plan.segments
    cleanup = kinds == CLEANUP
    chosen = np.array(
        [
            seg[i].cutting and seg[i].cleanup == cleanup and (cleanup or seg[i].kind in kinds)
            for i in run.segment
        ],
        dtype=bool,
    )
    return chosen & (run.since_cusp >= settle_s) & run.autonomous


def summarize(
    run: SimRun,
    plan: Plan,
    *,
    cut_width: float,
    settle_s: float = 1.0,
    field: BaseGeometry | None = None,
) -> dict[str, Any]:
    mask = stats_mask(run, plan, settle_s)
    all_stats = error_stats(run.e[mask])
    fwd = error_stats(run.e[mask & (run.direction > 0)])
    rev = error_stats(run.e[mask & (run.direction < 0)])
    turns = error_stats(run.e[stats_mask(run, plan, settle_s, ("turn",))])
    cleanup = error_stats(run.e[stats_mask(run, plan, settle_s, CLEANUP)])
    if field is not None:
        area, source = field, "given"
    elif plan.field is not None:
        area, source = plan.field, "plan"
    else:
        area, source = planned_area(plan, cut_width), "planned cutting segments"
    cutting = np.array([plan.segments[i].cutting for i in run.segment], dtype=bool)
    mowed = mowed_area(cutting_runs(run.xy, cutting, run.segment), cut_width)

    def r(v: float, nd: int = 4) -> float | None:
        return None if math.isnan(v) else round(v, nd)

    return {
        "cross_track_rms_m": r(all_stats["rms"]),
        "cross_track_p95_m": r(all_stats["p95"]),
        "cross_track_max_m": r(all_stats["max"]),
        "cross_track_rms_forward_m": r(fwd["rms"]),
        "cross_track_rms_reverse_m": r(rev["rms"]),
        "cross_track_p95_forward_m": r(fwd["p95"]),
        "cross_track_p95_reverse_m": r(rev["p95"]),
        "cross_track_max_forward_m": r(fwd["max"]),
        "cross_track_max_reverse_m": r(rev["max"]),
        "cross_track_turn_rms_m": r(turns["rms"]),
        "cross_track_turn_p95_m": r(turns["p95"]),
        "cross_track_turn_max_m": r(turns["max"]),
        "cross_track_cleanup_rms_m": r(cleanup["rms"]),
        "cross_track_cleanup_max_m": r(cleanup["max"]),
        "missed_fraction": r(missed_fraction(area, mowed), 5),
        "field_source": source,
        "field_area_m2": round(float(area.area), 1),
        "duration_s": round(run.duration_s, 2),
        "wall_time_s": round(run.wall_s, 3),
        "real_time_factor": round(run.duration_s / run.wall_s, 1) if run.wall_s > 0 else None,
        "completed": run.completed,
        "halted_reason": None if run.completed else run.halted_reason or "timeout",
        "halted_message": run.halted_message,
        "cusps": run.cusps,
        "distance_m": round(float(run.dist[-1]) if len(run.dist) else 0.0, 2),
        "settle_window_s": settle_s,
        "rejected_nmea": run.rejected_nmea,
    }


def track_geojson(run: SimRun, plan: Plan, stats: dict[str, Any] | None = None) -> PlanCollection:
    """The cutter centre as driven, one LineString per plan segment visit, in the plan's coordinates."""
    features: list[PlanFeature] = []
    n = len(run.t)
    i = 0
    while i < n:
        j = i
        while j + 1 < n and run.segment[j + 1] == run.segment[i]:
            j += 1
        pts = run.xy[i : min(j + 2, n)]  # share the joint with the next piece
        if len(pts) >= 2:
            seg = plan.segments[int(run.segment[i])]
            if plan.frame is not None:
                coords = [[round(a, 9), round(b, 9)] for a, b in plan.frame.coords_to_wgs84(pts)]
            else:
                coords = [[round(float(a), 4), round(float(b), 4)] for a, b in pts]
            direction: Direction = "forward" if int(run.direction[i]) > 0 else "reverse"
            features.append(
                plan_feature(
                    len(features),
                    seg.kind,
                    direction,
                    seg.cutting,
                    coords,
                    plan_seq=seg.seq,
                    t_start_s=round(float(run.t[i]), 2),
                )
            )
        i = j + 1
    origin = {} if plan.frame is None else {"origin": [plan.frame.lon0, plan.frame.lat0]}
    return collection(features, stats, **origin)
