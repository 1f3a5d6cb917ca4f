"""Continuous-curvature S-shifts: clothoid (Euler spiral) transitions between straight and arc.

A path made of straights and arcs jumps in curvature where they meet, and the steering of an Ackermann
mower cannot jump: its angle follows the curvature as ``tan(delta) = L kappa`` (the paper's eq. (1) with
R = 1 / kappa) and turns at a bounded rate. Along a clothoid the curvature changes linearly with arc length,
``kappa' = sigma`` (the sharpness), so at speed ``v`` the steering turns at

    d delta / dt = v L sigma / (1 + (L kappa)^2) <= v L sigma                                        (C1)

and a sharpness of :func:`sharpness_for` keeps that within a share of the actuator's rate at the speed the
mower drives the manoeuvre. The S-shift is then, like the continuous-curvature paths of Fraichard and
Scheuer (2004), clothoid -> arc -> clothoid -> clothoid -> arc -> clothoid: curvature from 0 up to +kappa_p,
held, down through 0 to -kappa_p, held, back to 0. Its two halves are point-symmetric about the inflection,
so the shift is ``2 y_mid`` sideways and ``2 x_mid`` along the line. A short shift never reaches
``kappa_max = 1 / R`` (then ``kappa_p < kappa_max`` and the arcs have zero length), so every curve is at
radius R or wider. A shift wider than the half turn allows gets a straight across the middle.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from backend.planning.geometry import CURVE_STEP_M
from protocol.vehicle import DEFAULT_PROFILE

#: integration step along the clothoids (m); the curves are sampled from it at CURVE_STEP_M or finer
INTEGRATION_STEP_M = 0.005


def sharpness_for(wheelbase: float, steer_rate: float, speed: float, margin: float = 0.5) -> float:
    """Largest curvature change per metre (1/m2) whose steering rate (C1) at ``speed`` stays within
    ``margin`` of ``steer_rate`` (rad/s), the share the follower's speed profile keeps to."""
    return margin * steer_rate / (wheelbase * speed)


#: the speed the follower keeps after a cusp until it is on the new line (``PathFollower.settle_speed``),
#: at which the round trip's S-shifts are driven
SHIFT_SPEED_MPS = 0.5


def _half_profile(u: float, sigma: float, kmax: float) -> list[tuple[float, float, float]]:
    """(length, curvature at start, curvature at end) of the pieces from the start to the inflection."""
    ramp = kmax / sigma
    if u <= ramp:
        return [(u, 0.0, sigma * u), (u, sigma * u, 0.0)]
    return [(ramp, 0.0, kmax), (u - ramp, kmax, kmax), (ramp, kmax, 0.0)]


def _integrate(pieces: list[tuple[float, float, float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arc length, heading and (x, y) along pieces of linear curvature, from the origin heading +x."""
    s_parts, k_parts = [np.zeros(1)], [np.zeros(1)]
    s0 = 0.0
    for length, k0, k1 in pieces:
        if length <= 0:
            continue
        n = max(1, math.ceil(length / INTEGRATION_STEP_M))
        t = np.linspace(0.0, 1.0, n + 1)[1:]
        s_parts.append(s0 + t * length)
        k_parts.append(k0 + t * (k1 - k0))
        s0 += length
    s = np.concatenate(s_parts)
    k = np.concatenate(k_parts)
    k[0] = pieces[0][1] if pieces else 0.0
    ds = np.diff(s)
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (k[:-1] + k[1:]) * ds)])  # exact for linear kappa
    # chord direction of a step: the heading at its middle (second-order accurate)
    h_mid = 0.5 * (heading[:-1] + heading[1:]) + (k[:-1] - k[1:]) * ds / 8.0
    steps = np.column_stack([np.cos(h_mid), np.sin(h_mid)]) * ds[:, None]
    xy = np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    return s, heading, xy


def _mid_lateral(u: float, sigma: float, kmax: float) -> float:
    return float(_integrate(_half_profile(u, sigma, kmax))[2][-1, 1])


@functools.lru_cache(maxsize=256)
def _solve(lateral: float, radius: float, sigma: float) -> tuple[float, float]:
    """(u, straight across the middle) of the shift of ``lateral`` (> 0) metres."""
    kmax = 1.0 / radius
    ramp = kmax / sigma
    # the half turns the heading by sigma u^2 (no arc) or kmax u (with one); a quarter turn at most
    u_90 = math.sqrt(math.pi / (2 * sigma)) if sigma * ramp * ramp >= math.pi / 2 else math.pi / (2 * kmax)
    lat_90 = 2 * _mid_lateral(u_90, sigma, kmax)
    if lateral >= lat_90:
        return u_90, lateral - lat_90
    lo, hi = 0.0, u_90
    for _ in range(60):
        u = 0.5 * (lo + hi)
        if 2 * _mid_lateral(u, sigma, kmax) < lateral:
            lo = u
        else:
            hi = u
    return 0.5 * (lo + hi), 0.0


def cc_shift_points(lateral: float, radius: float, sigma: float) -> np.ndarray:
    """The S-shift in its own frame: from the origin heading +x to (along, lateral) heading +x, left
    positive; points at most CURVE_STEP_M apart, the end exactly on the target line."""
    return _shift_points(round(lateral, 12), radius, sigma).copy()


@functools.lru_cache(maxsize=256)
def _shift_points(lateral: float, radius: float, sigma: float) -> np.ndarray:
    sign = 1.0 if lateral >= 0 else -1.0
    lat = abs(lateral)
    u, middle = _solve(lat, radius, sigma)
    _, _, xy = _integrate(_half_profile(u, sigma, 1.0 / radius))
    # the second half is the first turned by 180 degrees about the shift's centre: the inflection, or
    # the middle of the straight across
    centre = xy[-1] + [0.0, middle / 2]
    parts = [xy]
    if middle > 0:
        n = max(1, math.ceil(middle / INTEGRATION_STEP_M))
        t = np.linspace(0.0, middle, n + 1)[1:-1]
        parts.append(xy[-1] + np.column_stack([np.zeros_like(t), t]))
    parts.append((2 * centre - xy[::-1])[0 if middle > 0 else 1 :])
    pts = _resample(np.vstack(parts))
    pts[:, 1] *= sign
    pts[-1, 1] = sign * lat
    pts.flags.writeable = False
    return pts


def _resample(pts: np.ndarray, step: float = CURVE_STEP_M) -> np.ndarray:
    """Points of the fine integration, one at every ``step`` (or a little less) of arc length."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    n = max(1, math.ceil(s[-1] / step))
    targets = np.linspace(0.0, s[-1], n + 1)
    idx = np.unique(np.searchsorted(s, targets - 1e-12))
    idx = np.clip(idx, 0, len(s) - 1)
    if idx[-1] != len(s) - 1:
        idx = np.append(idx, len(s) - 1)
    return pts[idx].copy()


def cc_shift_length(lateral: float, radius: float, sigma: float) -> float:
    """Distance along the line that a continuous-curvature S-shift of ``lateral`` metres takes."""
    if abs(lateral) < 1e-9:
        return 0.0
    return _shift_length(round(abs(lateral), 12), radius, sigma)


@functools.lru_cache(maxsize=1024)
def _shift_length(lateral: float, radius: float, sigma: float) -> float:
    """:func:`cc_shift_length` of a positive ``lateral``: a plan asks for the same few shifts (one W, the
    loops' spacing) thousands of times."""
    u, _ = _solve(lateral, radius, sigma)
    _, _, xy = _integrate(_half_profile(u, sigma, 1.0 / radius))
    return float(2 * xy[-1, 0])


DEFAULT_SHARPNESS = sharpness_for(
    DEFAULT_PROFILE.wheelbase_m, math.radians(DEFAULT_PROFILE.steer_rate_deg_s), SHIFT_SPEED_MPS
)

__all__ = ["DEFAULT_SHARPNESS", "SHIFT_SPEED_MPS", "cc_shift_length", "cc_shift_points", "sharpness_for"]
