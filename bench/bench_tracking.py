"""Tracking benchmark: every tracker on the planner's own plan of the seed paper's field, a 1 m step and the
paper's own experiment.

Prints two tables. All runs at 1.5 m/s, GNSS 5 Hz, 0.1 s latency, 1 cm white noise + 1 cm drift, 0.15 s
steering lag, 40 deg/s, 30 deg; cross-track against the true cutter centre (0.8 m ahead of the rear axle):

- field: the paper's polygon field (``backend.planning.sample_fields.PAPER_FIELD``, 13 500 m2) planned by
  ``backend.planning.plan_field`` with W = 1.2 m, R = 2.77 m, pattern auto and round_trip (the paper's): swath
  ends with a cusp followed by a cutting S-shift (clothoids into and out of its arcs; in reverse after 0.6 m
  backed up straight), headland passes around the boundary. rms/p95/max
  over the cutting swaths and headland passes (1 s after each cusp left out), per direction (F, R); turn = the
  cutting S-shifts; missed = unmowed share of the field as actually driven (plan = the plan's own prediction).
- step: a 40 m straight line started 1 m to the side, forward and in reverse; settling = distance travelled by
  the rear axle until the true cutter centre's |e| < 5 cm for good (the same definition both ways; in reverse
  the cutter trails and first swings further out).
- paper exp.: the paper's section VI run, start (-1, 0), eight 30 m lines 1.2 m apart ending at (8.4, 0);
  its rms includes the initial 1 m step; missed over the 9.6 m x 30 m block.
- matched / mismatched: the delay-aware LQR on the paper field (pattern auto) with the simulator agreeing
  with the controller's model exactly, then disagreeing (``onboard_agent.sim.faults``): 5 % longitudinal
  slip, 1 deg steering backlash, +-30 ms GNSS latency jitter, a 0.3 m antenna lever arm on a 10 deg slope
  (downhill to the south), each alone and all together; supervised as a mission is (``off_path``, the deck
  kept in the field), so a run the supervisor stops says why. The last row drives all four with tilt
  compensation: the receiver reports roll and pitch (PASHR) and the agent knows its antenna is 0.3 m up;
  without it the lever arm's 5 cm downhill lean is invisible to everything on board.

The first tables run unsupervised: they measure the trackers, not the safety envelope.

Usage: python bench/bench_tracking.py [--quick] [--jobs N] [--mismatch-only] (--quick: the first 20 swaths
of each plan only).
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

from shapely.geometry import mapping

from backend.planning import PlanParams, plan_field
from backend.planning.sample_fields import paper_field
from onboard_agent.control.registry import make_controller
from onboard_agent.control.zhou import ZhouController
from onboard_agent.plan import load_field, load_plan
from onboard_agent.safety import deck_outline
from onboard_agent.sim.faults import SimFault
from onboard_agent.sim.metrics import settling_distance
from onboard_agent.sim.reference_plans import paper_experiment_plan, straight_plan
from onboard_agent.sim.report import summarize
from onboard_agent.sim.runner import SimConfig, simulate

CUT_WIDTH = 1.2
TURN_RADIUS = 2.77
PATTERNS = ("auto", "round_trip")
MISMATCHES: list[tuple[str, tuple[SimFault, ...]]] = [
    ("matched (the controller's model)", ()),
    ("5 % slip", (SimFault("slip", 0.05),)),
    ("1 deg backlash", (SimFault("steering_backlash", 1.0),)),
    ("+-30 ms latency jitter", (SimFault("latency_jitter", 0.03),)),
    ("0.3 m lever arm, 10 deg slope", (SimFault("lever_arm", 0.3), SimFault("slope", 10.0))),
]
MISMATCHES.append(("all four together", tuple(f for _, faults in MISMATCHES for f in faults)))
#: rows driven with tilt compensation: the receiver reports roll and pitch, the agent knows the antenna height
TILT_COMPENSATED = {"all four, tilt-compensated": MISMATCHES[-1][1]}
MISMATCHES.extend(TILT_COMPENSATED.items())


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


def paper_feature() -> dict[str, Any]:
    """The seed paper's field as a GeoJSON feature (local metres)."""
    return {"type": "Feature", "properties": {"name": "paper"}, "geometry": mapping(paper_field())}


def field_plan(pattern: str, quick: bool) -> dict[str, Any]:
    """The planner's plan of the paper field as plan GeoJSON (local metres, with the field)."""
    field = paper_field()
    plan = plan_field(
        field, PlanParams(cut_width_m=CUT_WIDTH, min_turn_radius_m=TURN_RADIUS, pattern=pattern)
    )
    fc = plan.to_feature_collection()
    fc["field"] = mapping(field)
    if quick:
        feats = fc["features"]
        swaths = [i for i, f in enumerate(feats) if f["properties"]["kind"] == "swath"]
        if len(swaths) > 20:
            fc["features"] = feats[: swaths[20]]
            fc.pop("field")
    return fc


def field_run(entry: Entry, doc: dict[str, Any]) -> dict:
    plan = load_plan(doc, local=True)
    run = simulate(plan, controller_for(entry), SimConfig(seed=1, safety=None))
    return summarize(run, plan, cut_width=CUT_WIDTH)


def mismatch_run(faults: tuple[SimFault, ...], doc: dict[str, Any], tilt_compensated: bool = False) -> dict:
    plan = load_plan(doc, local=True)
    field = load_field(paper_feature(), None)  # the geofence: the whole field
    cfg = SimConfig(seed=1, faults=faults, geofence_field=field)
    if tilt_compensated:
        cfg.gnss = replace(cfg.gnss, attitude=True)
        cfg.antenna_height = next(f.value for f in faults if f.kind == "lever_arm")
    cfg.body_outline = deck_outline(cfg.cutter_offset, CUT_WIDTH)
    run = simulate(plan, make_controller("lqr"), cfg)
    return summarize(run, plan, cut_width=CUT_WIDTH)


def step_run(entry: Entry, direction: str) -> float:
    length = 40.0
    plan = load_plan(straight_plan(length, direction), local=True)
    y0 = 0.0 if direction == "forward" else length
    cfg = SimConfig(seed=2, start_pose=(-1.0, y0, math.pi / 2), max_time_s=90.0, safety=None)
    run = simulate(plan, controller_for(entry), cfg)
    return settling_distance(run.dist, run.e)


def experiment_run(entry: Entry) -> dict:
    plan = load_plan(paper_experiment_plan(CUT_WIDTH, length=30.0), local=True)
    cfg = SimConfig(seed=3, start_pose=(-1.0, 0.0, math.pi / 2), safety=None)
    run = simulate(plan, controller_for(entry), cfg)
    out = summarize(run, plan, cut_width=CUT_WIDTH)
    first = run.segment == 0
    out["settling_m"] = settling_distance(run.dist[first], run.e[first])
    return out


def evaluate(job: tuple[str, Entry, Any]) -> Any:
    kind, entry, arg = job
    if kind == "field":
        return field_run(entry, arg)
    if kind == "step":
        return step_run(entry, arg)
    if kind == "mismatch":
        return mismatch_run(*arg)
    return experiment_run(entry)


def cm(v: float | None) -> str:
    return "  -  " if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:5.1f}"


def m(v: float | None) -> str:
    return "  -  " if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:5.2f}"


def print_field_table(title: str, stats: dict[str, Any], rows: list[tuple[Entry, dict]]) -> None:
    print(
        f"\n{title}: {stats['pattern']}, {stats['swaths']} swaths, {stats['reversals']} reversals, "
        f"{stats['path_length_m'] / 1000:.1f} km, "
        f"planned missed {100 * stats['predicted_missed_fraction']:.2f} %"
    )
    head = (
        f"{'controller':<27}| {'rmsF':>5} {'p95F':>5} {'maxF':>5} | {'rmsR':>5} {'p95R':>5} {'maxR':>5} | "
        f"{'turn':>5} {'tmax':>5} | {'miss%':>6} {'RTF':>5}"
    )
    print(head)
    print(f"{'':<27}| {'swaths + headland, cm (F fwd, R rev)':<37} | {'rms, max cm':<11} | {'%':>6} {'x':>5}")
    print("-" * len(head))
    for entry, f in rows:
        print(
            f"{entry.label:<27}| {cm(f['cross_track_rms_forward_m'])} {cm(f['cross_track_p95_forward_m'])} "
            f"{cm(f['cross_track_max_forward_m'])} | {cm(f['cross_track_rms_reverse_m'])} "
            f"{cm(f['cross_track_p95_reverse_m'])} {cm(f['cross_track_max_reverse_m'])} | "
            f"{cm(f['cross_track_turn_rms_m'])} {cm(f['cross_track_turn_max_m'])} | "
            f"{100 * f['missed_fraction']:6.2f} {f['real_time_factor']:5.0f}"
        )
    ours = rows[-1][1]
    print(
        f"{ours['duration_s']:.0f} s simulated, {ours['distance_m'] / 1000:.1f} km driven, "
        f"{ours['cusps']} cusps; not completed: {[e.label for e, f in rows if not f['completed']] or 'none'}"
    )


def print_mismatch_table(rows: list[tuple[str, dict]], quick: bool) -> None:
    print(
        "\nlqr on the paper field (pattern auto"
        + (", first 20 swaths" if quick else "")
        + "), matched and mismatched; supervised"
    )
    head = (
        f"{'simulator':<33}| {'rms':>5} {'p95':>5} {'max':>5} | {'turn':>5} {'tmax':>5} | {'miss%':>6} | "
        "stopped"
    )
    print(head)
    print(f"{'':<33}| {'swaths + headland, cm':<17} | {'rms, max cm':<11} | {'%':>6} |")
    print("-" * len(head))
    for label, f in rows:
        stop = "no" if f["halted_reason"] is None else f"{f['halted_reason']} at {f['duration_s']:.0f} s"
        print(
            f"{label:<33}| {cm(f['cross_track_rms_m'])} {cm(f['cross_track_p95_m'])} "
            f"{cm(f['cross_track_max_m'])} | {cm(f['cross_track_turn_rms_m'])} "
            f"{cm(f['cross_track_turn_max_m'])} | {100 * f['missed_fraction']:6.2f} | {stop}"
        )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--jobs", type=int, default=1, help="parallel runs (more than 1 lowers the RTF shown)")
    ap.add_argument("--mismatch-only", action="store_true", help="only the matched / mismatched table")
    args = ap.parse_args()
    if args.mismatch_only:
        doc = field_plan("auto", args.quick)
        jobs_m = [("mismatch", ENTRIES[-1], (f, doc, label in TILT_COMPENSATED)) for label, f in MISMATCHES]
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            found = list(pool.map(evaluate, jobs_m))
        print_mismatch_table(
            [(label, f) for (label, _), f in zip(MISMATCHES, found, strict=True)], args.quick
        )
        return 0

    plans: list[tuple[str, dict[str, Any]]] = []
    for pattern in PATTERNS:
        doc = field_plan(pattern, args.quick)
        same = [name for name, d in plans if d["features"] == doc["features"]]
        if same:
            print(f"pattern {pattern}: the planner's plan is the one of pattern {same[0]} (not run twice)")
            continue
        plans.append((pattern, doc))
    jobs: list[tuple[str, Entry, Any]] = [("field", e, doc) for _, doc in plans for e in ENTRIES]
    jobs += [("step", e, d) for e in ENTRIES for d in ("forward", "reverse")]
    jobs += [("exp", e, None) for e in ENTRIES]
    auto = dict(plans)[PATTERNS[0]]
    jobs += [("mismatch", ENTRIES[-1], (f, auto, label in TILT_COMPENSATED)) for label, f in MISMATCHES]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(evaluate, jobs))
    by_job = dict(zip(range(len(jobs)), results, strict=True))

    print(
        f"W = {CUT_WIDTH} m, R = {TURN_RADIUS} m, 1.5 m/s, GNSS 5 Hz / 0.1 s / 1 cm + 1 cm drift, "
        "steering lag 0.15 s"
    )
    n = len(ENTRIES)
    for k, (pattern, doc) in enumerate(plans):
        rows = [(e, by_job[k * n + i]) for i, e in enumerate(ENTRIES)]
        title = f"paper field, planner pattern {pattern}" + (" (first 20 swaths)" if args.quick else "")
        print_field_table(title, doc["stats"], rows)

    base = len(plans) * n
    head = f"{'controller':<27}| {'stepF':>5} {'stepR':>5} | {'rms':>5} {'p95':>5} {'miss%':>6} {'settl':>5}"
    print(f"\n{'':<27}| {'settling m':<11} | paper exp.: cm, %, m")
    print(head)
    print("-" * len(head))
    for i, entry in enumerate(ENTRIES):
        fwd, rev = by_job[base + 2 * i], by_job[base + 2 * i + 1]
        e = by_job[base + 2 * n + i]
        print(
            f"{entry.label:<27}| {m(fwd)} {m(rev)} | "
            f"{cm(e['cross_track_rms_m'])} {cm(e['cross_track_p95_m'])} "
            f"{100 * e['missed_fraction']:6.2f} {m(e['settling_m'])}"
        )
    print("-" * len(head))
    print(
        "targets: rms <= 2 cm and p95 <= 4 cm on swaths, step settling <= 6 m, each both directions, "
        "missed <= 1.0 % (paper: 7.15 % simulated, 8.89 % prototype), RTF >= 50 x."
    )
    first = base + 3 * n
    print_mismatch_table([(label, by_job[first + i]) for i, (label, _) in enumerate(MISMATCHES)], args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
