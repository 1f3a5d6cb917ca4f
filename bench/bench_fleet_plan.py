"""Fleet plan benchmark: one field split among 1-4 mowers, the makespan against one mower's time and the
predicted missed area of all regions together against the single-mower plan, and the smallest forecast
distance between two mowers' body outlines, each driving its region the way the schedule chose
(backend/planning/fleet_schedule.py: directions and start delays that keep the default 5 m safety
distance even with each mower off its forecast pace); the makespan counts the start delays.

Run: .venv/bin/python bench/bench_fleet_plan.py [WORD ...]   (only the fields whose name holds a word)

Target: two identical mowers finish in at most 0.55 of one mower's time, and miss no more than 0.1
percentage points more than one mower's plan does.
"""

from __future__ import annotations

import math
import sys
import time

from shapely.geometry import Point, Polygon

from backend.planning import PlanParams, plan_field
from backend.planning.fleet_split import Member, split_field
from backend.planning.sample_fields import paper_field
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile

PAPER_MOWER = VehicleProfile(name="paper", cut_width_m=1.2)
PROTOTYPE = VehicleProfile(name="prototype", cut_width_m=2.4, track_m=1.3)


def twenty_ha() -> Polygon:
    """About 20 ha: a rounded, lobed outline 615 x 417 m with two ponds."""
    n = 120
    pts = []
    for i in range(n):
        a = 2 * math.pi * i / n
        r = 1.098 * (1 + 0.05 * math.sin(3 * a) + 0.03 * math.cos(7 * a))
        pts.append((280 * r * math.cos(a), 190 * r * math.sin(a)))
    ponds = [Point(-120, 40).buffer(18, quad_segs=4), Point(110, -50).buffer(12, quad_segs=4)]
    return Polygon(pts, [p.exterior.coords for p in ponds])


FIELDS = {
    "paper field (13 500 m2), W 1.2 m": (paper_field, PAPER_MOWER),
    "20 ha, 2 ponds, W 2.4 m": (twenty_ha, PROTOTYPE),
}
ONLY = sys.argv[1:]


def run(name: str, field: Polygon, profile: VehicleProfile) -> None:
    params: PlanParams = plan_params(profile)
    t0 = time.perf_counter()
    alone = plan_field(field, params)
    single_s = alone.stats["est_duration_s"]
    single_missed = alone.stats["predicted_missed_fraction"]
    print(
        f"\n{name}: {field.area / 1e4:.2f} ha, one mower {single_s / 3600:.2f} h, "
        f"missed {100 * single_missed:.3f} % (planned in {time.perf_counter() - t0:.1f} s)"
    )
    print(
        f"{'mowers':>6s} {'makespan h':>10s} {'ratio':>6s} {'ideal':>6s} {'spread':>6s} "
        f"{'miss %':>7s} {'d miss pt':>9s} {'min d m':>7s} {'delays s':>16s} {'plan s':>7s}"
    )
    for n in (1, 2, 3, 4):
        t0 = time.perf_counter()
        split = split_field(field, [Member(params)] * n)
        wall = time.perf_counter() - t0
        times = [r.est_duration_s for r in split.regions]
        spread = max(times) / min(times)
        missed = split.predicted_missed_fraction
        gap = "-" if split.closest_approach_m is None else f"{split.closest_approach_m:.2f}"
        delays = "-" if split.schedule is None else "/".join(f"{d:.0f}" for d in split.schedule.delays_s)
        print(
            f"{n:6d} {split.makespan_s / 3600:10.2f} {split.makespan_s / single_s:6.3f} {1 / n:6.3f} "
            f"{spread:6.3f} {100 * missed:7.3f} {100 * (missed - single_missed):+9.3f} {gap:>7s} "
            f"{delays:>16s} {wall:7.1f}",
            flush=True,
        )


def main() -> None:
    print("ratio: fleet makespan / one mower's planned time; spread: slowest / fastest region;")
    print("d miss pt: predicted missed area of all regions together minus one mower's, in percentage points;")
    print("min d m: the smallest forecast distance between two mowers' body outlines (safety distance 5 m);")
    print("delays s: each region's start delay, slab order; makespan and ratio count them")
    for name, (make, profile) in FIELDS.items():
        if ONLY and not any(word in name for word in ONLY):
            continue
        run(name, make(), profile)


if __name__ == "__main__":
    main()
