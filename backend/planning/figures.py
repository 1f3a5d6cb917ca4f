"""The figures of a route as driven: its length, its cut, its turns, reversals and transits, its longest
run of backing and its duration. The planner gives them for the deck's route; the footprint stage gives
them again once it has added passes along the edges, so that they are those of the route the mower gets."""

from __future__ import annotations

from typing import Any

from backend.planning.objective import cusps
from backend.planning.reverse import longest_reverse_run
from backend.planning.timing import drive_seconds
from backend.planning.types import PlanParams, Segment


def turns(segments: list[Segment]) -> int:
    """Turns: runs of consecutive turn segments."""
    starts = [s.kind == "turn" and (i == 0 or segments[i - 1].kind != "turn") for i, s in enumerate(segments)]
    return sum(starts)


def route_figures(segments: list[Segment], params: PlanParams) -> dict[str, Any]:
    return {
        "path_length_m": sum(s.length for s in segments),
        "cutting_length_m": sum(s.length for s in segments if s.cutting),
        "turns": turns(segments),
        "reversals": cusps(segments),
        "transits": sum(1 for s in segments if s.kind == "transit"),
        "longest_reverse_run_m": longest_reverse_run(segments),
        "est_duration_s": drive_seconds(segments, params.speed_mps, params.reverse_speed_mps),
    }
