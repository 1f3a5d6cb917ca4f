"""Watching a mower driven by hand in a browser test."""

from __future__ import annotations

import math
from collections.abc import Callable


class CameRound:
    """A condition for wait_for: the mower got more than `away_m` from where it was when made, and is back
    within `back_m` of it; `far` is the farthest it got."""

    def __init__(self, where: Callable[[], tuple[float, float]], away_m: float = 4.0, back_m: float = 1.0):
        self.where = where
        self.start = where()
        self.away_m, self.back_m = away_m, back_m
        self.far = 0.0

    def __call__(self) -> bool:
        d = math.dist(self.where(), self.start)
        self.far = max(self.far, d)
        return self.far > self.away_m and d < self.back_m
