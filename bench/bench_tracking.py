"""Tracking benchmark: every tracker on the seed paper's field, a 1 m step and the paper's own experiment.

Prints one table. Scenarios (all at 1.5 m/s, GNSS 5 Hz, 0.1 s latency, 1 cm white noise + 1 cm drift,
0.15 s steering lag, 40 deg/s, 30 deg; cross-track against the true cutter centre):

- field: the paper's polygon field (13 500 m2), round-trip plan, W = 1.2 m swaths 1.2 m apart
  (no overlap), S-shifts of radius 3.2 m. rms/p95 over cutting swaths (1 s after each cusp left out), per
  direction; missed = unmowed share of the field as actually driven.
- step: a 40 m straight line started 1 m to the side, forward and in reverse; settling = distance travelled
  until |e| < 5 cm for good.
- paper exp.: the paper's section VI run, start (-1, 0), eight 30 m lines 1.2 m apart ending at (8.4, 0);
  its rms includes the initial 1 m step; missed over the 9.6 m x 30 m block.

Usage: python bench/bench_tracking.py [--quick] (--quick: the first 20 swaths of the field only).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from plan_fixtures import paper_experiment_plan, paper_field_plan, straight_plan

from onboard_agent.control.registry import make_controller
from onboard_agent.control.zhou import ZhouController
from onboard_agent.plan import load_plan
from onboard_agent.sim.metrics import settling_distance
from onboard_agent.sim.report import summarize
from onboard_agent.sim.runner import SimConfig, simulate

CUT_WIDTH = 1.2


@dataclass(frozen=True)
class Entry:
    label: str
    controller: str
    zhou_d_min: float | None = None


ENTRIES = [
    Entry("zhou (paper, d_min 1.0 m)", "zhou"),
    Entry("zhou (paper, d_min 0.3 m)", "zhou", zhou_d_min=0.3),
    Entry("pure_pursuit", "pure_pursuit"),
    Entry("stanley (reverse: pp)", "stanley"),
    Entry("lqr (delay-aware, ours)", "lqr"),
]


def controller_for(entry: Entry):
    if entry.zhou_d_min is not None:
        return ZhouController(d_min=entry.zhou_d_min, d_max=entry.zhou_d_min + 1.0)
    return make_controller(entry.controller)


def field_run(entry: Entry, quick: bool) -> dict:
    doc = paper_field_plan(CUT_WIDTH)
    if quick:
        feats = doc["features"]
        swaths = [i for i, f in enumerate(feats) if f["properties"]["kind"] == "swath"]
        doc = {**doc, "features": feats[: swaths[20]]}
        doc.pop("field")
    plan = load_plan(doc, local=True)
    run = simulate(plan, controller_for(entry), SimConfig(seed=1))
    return summarize(run, plan, cut_width=CUT_WIDTH)


def step_run(entry: Entry, direction: str) -> float:
    length = 40.0
    plan = load_plan(straight_plan(length, direction), local=True)
    y0 = 0.0 if direction == "forward" else length
    cfg = SimConfig(seed=2, start_pose=(-1.0, y0, math.pi / 2), max_time_s=90.0)
    run = simulate(plan, controller_for(entry), cfg)
    return settling_distance(run.dist, run.e)


def experiment_run(entry: Entry) -> dict:
    plan = load_plan(paper_experiment_plan(CUT_WIDTH, length=30.0), local=True)
    cfg = SimConfig(seed=3, start_pose=(-1.0, 0.0, math.pi / 2))
    run = simulate(plan, controller_for(entry), cfg)
    out = summarize(run, plan, cut_width=CUT_WIDTH)
    first = run.segment == 0
    out["settling_m"] = settling_distance(run.dist[first], run.e[first])
    return out


def evaluate(entry: Entry, quick: bool) -> dict:
    return {
        "field": field_run(entry, quick),
        "step_fwd": step_run(entry, "forward"),
        "step_rev": step_run(entry, "reverse"),
        "exp": experiment_run(entry),
    }


def cm(v: float | None) -> str:
    return "  -  " if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:5.2f}"


def m(v: float | None) -> str:
    return "  -  " if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:5.2f}"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--jobs", type=int, default=1, help="parallel runs (more than 1 lowers the RTF shown)")
    args = ap.parse_args()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(evaluate, ENTRIES, [args.quick] * len(ENTRIES)))

    title = "paper field" + (" (first 20 swaths)" if args.quick else "")
    print(f"{title}: W = {CUT_WIDTH} m, 1.5 m/s, GNSS 5 Hz / 0.1 s / 1 cm + 1 cm drift, steering lag 0.15 s")
    head = (
        f"{'controller':<27}| {'rms':>5} {'p95':>5} {'rmsF':>5} {'rmsR':>5} {'p95F':>5} {'p95R':>5} "
        f"{'max':>5} {'miss%':>6} {'RTF':>5} | {'stepF':>5} {'stepR':>5} | "
        f"{'rms':>5} {'p95':>5} {'miss%':>6} {'settl':>5}"
    )
    units = (
        f"{'':<27}| {'field, cm (F fwd, R rev)':<41} {'%':>6} {'x':>5} | {'m':>5} {'m':>5} | "
        f"{'paper exp. cm':<11} {'%':>6} {'m':>5}"
    )
    print(head)
    print(units)
    print("-" * len(head))
    for entry, r in zip(ENTRIES, results, strict=True):
        f, e = r["field"], r["exp"]
        print(
            f"{entry.label:<27}| {cm(f['cross_track_rms_m'])} {cm(f['cross_track_p95_m'])} "
            f"{cm(f['cross_track_rms_forward_m'])} {cm(f['cross_track_rms_reverse_m'])} "
            f"{cm(f['cross_track_p95_forward_m'])} {cm(f['cross_track_p95_reverse_m'])} "
            f"{cm(f['cross_track_max_m'])} {100 * f['missed_fraction']:6.2f} {f['real_time_factor']:5.0f} | "
            f"{m(r['step_fwd'])} {m(r['step_rev'])} | "
            f"{cm(e['cross_track_rms_m'])} {cm(e['cross_track_p95_m'])} {100 * e['missed_fraction']:6.2f} "
            f"{m(e['settling_m'])}"
        )
    ours = results[-1]["field"]
    print("-" * len(head))
    print(
        f"targets: field rms <= 2 cm and p95 <= 4 cm both directions, step settling <= 6 m, missed <= 1.0 % "
        f"(paper: 7.15 % simulated, 8.89 % prototype), RTF >= 50 x.  field time {ours['duration_s']:.0f} s "
        f"simulated, {ours['distance_m'] / 1000:.1f} km driven, {ours['cusps']} cusps."
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
