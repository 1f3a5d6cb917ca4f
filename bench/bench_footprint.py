"""What keeping the whole vehicle in the field costs: planning time, body sweep, margin and missed area.

Each row plans one field for one vehicle: the deck alone (explicit numbers, as before vehicle profiles),
the default profile (1.2 m deck on a 2.35 x 1.6 m body) and the paper's prototype deck (2.4 m on the
same chassis, the body inside the deck's width). Planning time includes the body sweep and, where the
body still reached out, the planning again with a wider margin (``tries``).

Run: .venv/bin/python bench/bench_footprint.py [--quick]   (--quick: the paper field only)
"""

from __future__ import annotations

import sys
import time

from bench_planner import big_field, paper

from backend.planning import PlanningError, PlanParams, plan_field
from backend.planning.vehicle import plan_params
from protocol.vehicle import VehicleProfile

R = VehicleProfile().min_turn_radius_m


def vehicles(width: float) -> dict[str, PlanParams]:
    return {
        f"deck only, W = {width:g} m": PlanParams(width, R),
        f"profile, W = {width:g} m": plan_params(VehicleProfile(cut_width_m=width)),
    }


def row(field_name: str, name: str, field, params: PlanParams) -> None:
    t0 = time.perf_counter()
    try:
        plan = plan_field(field, params)
    except PlanningError as exc:
        print(f"{field_name:14s} {name:22s} error: {exc}")
        return
    wall = time.perf_counter() - t0
    s = plan.stats
    print(
        f"{field_name:14s} {name:22s} {wall:7.2f} {s['footprint_attempts']:5d} "
        f"{s['body_sweep_seconds']:7.3f} "
        f"{s['body_margin_m']:7.2f} {s['body_clearance_m']:9.3f} {s['violations']:4d} "
        f"{100 * s['predicted_missed_fraction']:7.3f} {len(s['unmowed_regions']):5d}"
    )


def main() -> None:
    quick = "--quick" in sys.argv
    print(
        f"{'field':14s} {'vehicle':22s} {'plan s':>7s} {'tries':>5s} {'sweep s':>7s} {'margin':>7s} "
        f"{'clearance':>9s} {'viol':>4s} {'miss %':>7s} {'holes':>5s}"
    )
    plan_field(paper(), PlanParams(1.2, R))  # warm-up: imports and first-call set-up are not planning
    fields = [("paper field", paper(), (1.2, 2.4))]
    if not quick:
        fields.append(("100 ha", big_field(), (2.4,)))
    for field_name, field, widths in fields:
        for w in widths:
            for name, params in vehicles(w).items():
                row(field_name, name, field, params)
    print("tries: plannings until the body swept along the plan stayed in the field (margin grown each time)")


if __name__ == "__main__":
    main()
