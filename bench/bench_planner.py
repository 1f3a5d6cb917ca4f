"""Coverage planner benchmark: missed area, path length ratio, time and constraint status per field.

Run: .venv/bin/python bench/bench_planner.py [--vehicle] [WORD ...]   (only the rows whose name holds one
of the words; ``--vehicle``: the default vehicle profile, its body wider than its deck, instead of the deck
alone)
"""

from __future__ import annotations

import dataclasses
import math
import resource
import sys
import time

from field_shapes import FAIRWAYS, LAWNS, REAL, SEAMS
from shapely.geometry import Point, Polygon, box

from backend.planning import PlanningError, PlanParams, plan_field
from backend.planning.metrics import check_constraints
from backend.planning.reverse import longest_reverse_run
from backend.planning.sample_fields import paper_field
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile

W, R = 1.2, 2.77


def paper() -> Polygon:
    """The seed paper's field."""
    return paper_field()


def big_field() -> Polygon:
    """About 100 ha, 200 vertices, 10 ponds."""
    n = 200
    pts = []
    for i in range(n):
        a = 2 * math.pi * i / n
        r = 560 * (1 + 0.06 * math.sin(5 * a) + 0.03 * math.cos(11 * a))
        pts.append((r * math.cos(a), r * math.sin(a)))
    outer = Polygon(pts)
    ponds = []
    for k in range(10):
        a = 2 * math.pi * k / 10
        c = (
            Point(300 * math.cos(a), 300 * math.sin(a))
            if k % 2
            else Point(150 * math.cos(a), 150 * math.sin(a))
        )
        ponds.append(c.buffer(12 + 2 * k, quad_segs=4))
    return Polygon(outer.exterior.coords, [p.exterior.coords for p in ponds])


def park() -> Polygon:
    trees = [Point(15 + 14 * i, 12 + 13 * j).buffer(0.4, quad_segs=3) for i in range(6) for j in range(4)]
    return Polygon(box(0, 0, 100, 64).exterior.coords, [t.exterior.coords for t in trees])


def acute() -> Polygon:
    a = math.radians(15)
    return Polygon([(0, 0), (200 * math.cos(a), 200 * math.sin(a)), (200, 0)]).union(box(150, -40, 200, 0))


FIELDS = {
    "paper field": (paper, {}),
    "L shape": (lambda: Polygon([(0, 0), (120, 0), (120, 40), (40, 40), (40, 110), (0, 110)]), {}),
    "U shape": (
        lambda: Polygon([(0, 0), (120, 0), (120, 90), (85, 90), (85, 30), (35, 30), (35, 90), (0, 90)]),
        {},
    ),
    "15 deg corner": (acute, {}),
    "thin strip 23 deg": (
        lambda: Polygon(
            [
                (0, 0),
                (300 * math.cos(0.4), 300 * math.sin(0.4)),
                (300 * math.cos(0.4) - 12 * math.sin(0.4), 300 * math.sin(0.4) + 12 * math.cos(0.4)),
                (-12 * math.sin(0.4), 12 * math.cos(0.4)),
            ]
        ),
        {},
    ),
    "park, 24 trees": (park, {}),
    "100 ha, 200 vertices, 10 ponds": (big_field, {"cut_width_m": 2.4}),
    "100 ha, same, W = 1.2 m": (big_field, {}),
}


VEHICLE = "--vehicle" in sys.argv[1:]
ONLY = [word for word in sys.argv[1:] if word != "--vehicle"]


def params_for(**kw) -> PlanParams:
    """The deck alone (W, R), or with ``--vehicle`` the default vehicle profile (its body included)."""
    if VEHICLE:
        return dataclasses.replace(plan_params(VehicleProfile(cut_width_m=kw.pop("cut_width_m", W))), **kw)
    return PlanParams(cut_width_m=kw.pop("cut_width_m", W), min_turn_radius_m=R, **kw)


def row(name: str, field: Polygon, repeat: int = 3, **kw) -> None:
    """One table row; planning time is the median of ``repeat`` runs (the plan itself is deterministic)."""
    if ONLY and not any(word in name for word in ONLY):
        return
    params = params_for(**kw)
    runs = []
    try:
        for _ in range(repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            plan = plan_field(field, params)
            runs.append((time.perf_counter() - t0, time.process_time() - c0, plan))
    except PlanningError as exc:
        print(f"{name:40s} error: {exc}")
        return
    runs.sort(key=lambda r: r[0])
    wall, cpu, plan = runs[len(runs) // 2]
    s = plan.stats
    c = check_constraints(plan.segments, field, params.cut_width_m, R, plan.exempt)
    ratio = s["path_length_m"] * params.cut_width_m / s["field_area_m2"]
    status = "ok" if c["ok"] else f"BROKEN {c}"
    biggest = max((r["area_m2"] for r in s.get("unmowed_regions", [])), default=0.0)
    back = longest_reverse_run(plan.segments)
    print(
        f"{name:40s} {s['pattern']:13s} {s['headland_passes']:2d} {s['angle_deg']:7.1f} "
        f"{100 * s['predicted_missed_fraction']:8.3f} {ratio:7.3f} {s['planning_seconds']:7.3f} "
        f"{s['sweep_seconds']:6.3f} {wall:7.3f} {cpu:6.3f} {biggest:6.1f} {back:6.1f}  {status}"
    )


def main() -> None:
    print(f"W = {W} m (100 ha field: 2.4 m), R = {R} m, curves at the cutter 0.8 m ahead of the rear axle")
    print("cpu s: this process's CPU time, which a loaded machine stretches less than the wall time;")
    print("left: the largest piece left uncut (m2) that stats.unmowed_regions names;")
    print("back: the longest drive in reverse without cutting (m), consecutive segments together")
    if VEHICLE:
        print("vehicle: the default profile (body 1.6 m wide over a 1.2 m deck, 2.35 m long)")
    print(
        f"{'field':40s} {'pattern':13s} {'hp':>2s} {'angle':>7s} {'miss %':>8s} {'len/ideal':>7s} "
        f"{'plan s':>7s} {'sweep':>6s} {'wall s':>7s} {'cpu s':>6s} {'left':>6s} {'back':>6s}  constraints"
    )
    plan_field(paper(), params_for())  # warm-up: imports and first-call set-up are not planning
    for name, (make, kw) in FIELDS.items():
        row(name, make(), repeat=1 if "100 ha" in name else 3, **kw)
    for title, group in (
        ("fairway-like fields", FAIRWAYS),
        ("small lawns", LAWNS),
        ("seams between cells at two angles", SEAMS),
        ("Fields2Cover's test parcels", REAL),
    ):
        print(f"\n{title}:")
        for name, make in group.items():
            row(f"  {name}", make(), repeat=1)
    f = paper()
    print("\npaper field, each pattern:")
    for pattern in ("round_trip", "boustrophedon"):
        row(f"  {pattern}", f, pattern=pattern)
    row("  round_trip, 2 passes", f, pattern="round_trip", headland_passes=2)
    row("  paper's pure round trip, no headland", f, pattern="round_trip", headland_passes=0, angle_deg=0.0)
    print("\ntracker options and per-cell angles:")
    row("  paper, curves at R (no offset)", f, reference_offset_m=0.0)
    row("  paper, 2 m before reverse shifts", f, reverse_lead_m=2.0)
    row("  paper, 2 m lead, 2 passes", f, pattern="round_trip", reverse_lead_m=2.0, headland_passes=2)
    for name in ("L shape", "U shape"):
        row(f"  {name}, one angle", FIELDS[name][0](), per_cell_angles=False)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\npeak RSS of this process (all fields) {rss:.0f} MB")
    print("targets, paper field: missed <= 0.3 %, length <= 1.05 x, time <= 0.15 s")
    print("targets: lawn <= 0.5 %, with the obstacle <= 0.8 %, every fairway <= 1.0 %;")
    print("         planning <= 1.5 s up to 5 ha and 300 vertices, <= 3 s at 100 ha")
    print("reference: the paper 7.15 % missed; Fields2Cover 2.1: 0.67 %, 1.063 x, 0.14 s")


if __name__ == "__main__":
    main()
