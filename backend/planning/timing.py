"""How long a plan takes to drive: the speed profile the mower's path follower keeps.

The onboard follower (``onboard_agent/control/follower.py`` and ``speed.py``) drives each leg (a run of
segments in one direction, between cusps) with

- a speed limit along the leg: the nominal speed, ``sqrt(a_lat / |kappa|)``, and what the steering rate
  allows where the curvature changes (``margin * rate / |d atan(L kappa) / ds|``), never below ``v_min``;
- a braking curve to the creep speed at the leg's end, and acceleration from standstill at its start;
- after every cusp, the settle speed until the mower is back on the line;
- at every cusp a stop, then the wheels turned to the new leg's first curvature before it moves on.

:func:`drive_seconds` integrates that profile along the plan. Its constants are the follower's defaults.
The curvature is taken from the plan's own points, so the clothoids of a continuous-curvature S-shift
(:mod:`.clothoid`) count at the speed their steering rate allows, and a straight-to-arc join at the crawl
the steering forces there; each cusp adds its stop and the wait, standing, for the wheels to reach the new
leg's first steering angle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from backend.planning.types import Segment

ACCEL = 0.8  # m/s2, up and down
CREEP = 0.15  # m/s at a leg's end
A_LAT = 1.0  # m/s2
RATE_MARGIN = 0.5
V_MIN = 0.3  # m/s: the curvature limits never ask for less
STEER_RATE = math.radians(40.0)  # rad/s
WHEELBASE = 1.6  # m
SETTLE_SPEED = 0.5  # m/s after a cusp until the mower is on the new leg
SETTLE_M = 1.25  # m driven at the settle speed after a cusp (the follower settles within about this)
PRESTEER_MAX_S = 2.5  # s: the follower moves on after this even if the steering is not there yet
STOP_S = CREEP / ACCEL  # s from the creep speed to standstill
GRID_M = 0.1


def _legs(segments: Sequence[Segment]) -> list[tuple[str, np.ndarray]]:
    """(direction, points) of each leg: consecutive segments in one direction, joints not repeated."""
    legs: list[list[np.ndarray]] = []
    dirs: list[str] = []
    last_dir = None
    for s in segments:
        pts = s.coords
        if len(pts) < 2:
            continue
        if s.direction != last_dir:
            legs.append([pts])
            dirs.append(s.direction)
            last_dir = s.direction
            continue
        prev = legs[-1][-1][-1]
        legs[-1].append(pts[1:] if np.hypot(*(pts[0] - prev)) < 1e-6 else pts)
    out = []
    for direction, parts in zip(dirs, legs, strict=True):
        p = np.vstack(parts)
        keep = np.concatenate([[True], np.hypot(*np.diff(p, axis=0).T) > 1e-9])
        p = p[keep]
        if len(p) >= 2:
            out.append((direction, p))
    return out


def _edge_curvature(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chord lengths and the curvature of every chord (the mean of its end vertices', as the follower
    measures it; the leg's end vertices count as straight)."""
    d = np.diff(p, axis=0)
    ln = np.hypot(d[:, 0], d[:, 1])
    h = np.arctan2(d[:, 1], d[:, 0])
    turn = (np.diff(h) + math.pi) % (2 * math.pi) - math.pi
    k_inner = turn / (0.5 * (ln[:-1] + ln[1:])) if len(turn) else np.zeros(0)
    kv = np.concatenate(([0.0], k_inner, [0.0]))
    return ln, 0.5 * (kv[:-1] + kv[1:])


def leg_seconds(p: np.ndarray, v_nom: float, after_cusp: bool) -> tuple[float, float, float]:
    """(seconds to drive leg ``p`` from standstill to standstill, steering angle at its start and end)."""
    ln, kappa = _edge_curvature(p)
    total = float(ln.sum())
    n = max(2, math.ceil(total / GRID_M) + 1)
    s = np.linspace(0.0, total, n)
    ds = float(s[1] - s[0])
    s0 = np.concatenate([[0.0], np.cumsum(ln)[:-1]])
    k = kappa[np.clip(np.searchsorted(s0, s, side="right") - 1, 0, len(ln) - 1)]
    delta = np.arctan(WHEELBASE * k)
    rate = np.abs(np.gradient(delta, ds)) if n > 2 else np.zeros(n)
    with np.errstate(divide="ignore"):
        v = np.minimum(v_nom, np.sqrt(A_LAT / np.maximum(np.abs(k), 1e-9)))
        v = np.minimum(v, RATE_MARGIN * STEER_RATE / np.maximum(rate, 1e-9))
    v = np.maximum(v, min(V_MIN, v_nom))
    if after_cusp:
        v = np.where(s < SETTLE_M, np.minimum(v, SETTLE_SPEED), v)
    v[-1] = CREEP
    v[0] = min(v[0], CREEP)
    # in v^2, braking in time for every limit ahead (and the stop at the end) is w[i] <= w[j] + c (j - i)
    # for every j > i, and accelerating from standstill w[i] <= w[j] + c (i - j) for every j < i
    c = 2.0 * ACCEL * ds
    idx = np.arange(n)
    w = v * v
    w = np.minimum.accumulate((w + c * idx)[::-1])[::-1] - c * idx
    w = np.minimum.accumulate(w - c * idx) + c * idx
    v = np.maximum(np.sqrt(w), CREEP)
    seconds = float((2.0 * ds / (v[:-1] + v[1:])).sum()) + STOP_S
    return seconds, float(delta[0]), float(delta[-1])


def drive_seconds(segments: Sequence[Segment], forward_mps: float, reverse_mps: float) -> float:
    """Seconds the follower takes to drive ``segments`` (forward legs at ``forward_mps``, reverse ones
    at ``reverse_mps``), cusps with their stop and steering included."""
    t = 0.0
    steer = 0.0
    first = True
    for seg_dir, p in _legs(segments):
        v_nom = reverse_mps if seg_dir == "reverse" else forward_mps
        seconds, start, end = leg_seconds(p, v_nom, not first)
        t += seconds + min(PRESTEER_MAX_S, abs(start - steer) / STEER_RATE)
        steer = end
        first = False
    return t
