"""The objective by which the planner compares whole plans: candidate swath angles of one pattern, and
the patterns with each other (round trip against boustrophedon, one angle per part against one per
large cell).

A plan's score is the time to drive it at the vehicle's speeds (:func:`drive_time`), plus
:data:`MISSED_WEIGHT` times what mowing the grass it leaves uncut would take, plus
:data:`UNRESOLVED_PRICE_S` for every transit that could not be planned inside the field. The cheap
estimate that ranks angles before any of them is planned is :mod:`.angle`'s.
"""

from __future__ import annotations

import itertools

from backend.planning.types import PlanParams, Segment

#: seconds charged for a transit that leaves the field: such a plan loses to any that has none
UNRESOLVED_PRICE_S = 1e6
#: grass left uncut costs this many times the time it would take to mow
MISSED_WEIGHT = 3.0
#: with pattern auto, a plan missing less than this share of the field is not compared further
GOOD_ENOUGH_MISSED = 0.01


def drive_time(segments: list[Segment], p: PlanParams) -> float:
    """Seconds to drive ``segments``: turns at the turning speed, reversing at the reverse speed, the
    rest at mowing speed, plus the pause at each change of direction."""
    t = 0.0
    for s in segments:
        if s.kind == "turn":
            v = min(p.turn_speed_mps, p.reverse_speed_mps) if s.direction == "reverse" else p.turn_speed_mps
        else:
            v = p.reverse_speed_mps if s.direction == "reverse" else p.speed_mps
        t += s.length / v
    return t + cusps(segments) * p.cusp_time_s


def cusps(segments: list[Segment]) -> int:
    """Changes of direction (forward to reverse and back) along ``segments``."""
    return sum(1 for a, b in itertools.pairwise(segments) if a.direction != b.direction)


def angle_score(segments: list[Segment], unresolved_transits: int, p: PlanParams) -> float:
    """What picks the best of one pattern's planned angles (before their coverage sweep)."""
    return drive_time(segments, p) + UNRESOLVED_PRICE_S * unresolved_transits


def plan_score(
    segments: list[Segment],
    unresolved_transits: int,
    missed_fraction: float,
    field_area_m2: float,
    p: PlanParams,
) -> float:
    """The score of a planned option with its coverage sweep; lower is better."""
    missed_time = missed_fraction * field_area_m2 / p.cut_width_m / p.speed_mps
    return drive_time(segments, p) + MISSED_WEIGHT * missed_time + UNRESOLVED_PRICE_S * unresolved_transits
