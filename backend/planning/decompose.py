"""Decomposition of the swath area into cells that a single sweep can cover.

The paper splits a working area whose angles exceed 180 degrees into several polygons. This is done here at
the level of the swath lines, which is the boustrophedon cell decomposition along the swath direction:
walking across the lines x' = kW, a cell continues while each line has exactly one interval that overlaps
the cell's previous interval; where a reflex corner or an exclusion zone splits or merges the intervals, the
open cells end and new ones begin. A convex polygon (all angles <= 180 degrees) is a single cell, exactly
the paper's case; an L or U shape gives one cell per arm, a field with a pond one cell on each side of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Swath:
    """One swath on line x' = ``x``: it must cover [a, b] in y' and may drive anywhere within [lo, hi]."""

    x: float
    a: float
    b: float
    lo: float
    hi: float


@dataclass
class Cell:
    """Consecutive swaths covered by one sweep; ``frame`` is set when the cell has its own swath angle
    (its swaths are then in that frame, not in the part's)."""

    swaths: list[Swath] = field(default_factory=list)
    frame: Any = None

    @property
    def length(self) -> float:
        return sum(s.b - s.a for s in self.swaths)


def clip_to_safe(x: float, need: np.ndarray, safe: np.ndarray) -> list[Swath]:
    """Pair each need interval with the safe centre interval(s) it overlaps; drop what no centre can reach."""
    out = []
    for a, b in need:
        for lo, hi in safe:
            ca, cb = max(a, lo), min(b, hi)
            if cb - ca > 1e-6:
                out.append(Swath(x, ca, cb, lo, hi))
    out.sort(key=lambda s: s.a)
    return out


def build_cells(lines: list[list[Swath]], min_overlap: float) -> list[Cell]:
    """Group the swaths of consecutive lines into cells (boustrophedon decomposition, see module doc).

    Two swaths on neighbouring lines belong together when the y' ranges the centre may use overlap by at
    least ``min_overlap`` (room for the line change) and their need intervals overlap.
    """

    def linked(p: Swath, q: Swath) -> bool:
        safe = min(p.hi, q.hi) - max(p.lo, q.lo)
        need = min(p.b, q.b) - max(p.a, q.a)
        return safe >= min_overlap and need > -min_overlap

    cells: list[Cell] = []
    open_cells: list[Cell] = []
    for row in lines:
        new_open: list[Cell] = []
        links = [[c for c in open_cells if linked(c.swaths[-1], s)] for s in row]
        for s, cand in zip(row, links, strict=True):
            if len(cand) == 1:
                c = cand[0]
                others = [t for t in row if linked(c.swaths[-1], t)]
                if len(others) == 1 and c not in new_open:
                    c.swaths.append(s)
                    new_open.append(c)
                    continue
            c = Cell([s])
            cells.append(c)
            new_open.append(c)
        open_cells = new_open
    return cells
