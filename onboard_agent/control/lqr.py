"""Delay-aware LQR tracker: a steering-lag state in the model and a latency-compensating pose predictor.

Error model at the rear axle, in the frame of the direction of travel (``s`` = +1 forward, -1 reverse, speed
``u = |v|``, path curvature ``kappa``, virtual steering ``d = s * delta``, its feed-forward
``d_ff = atan(L kappa)`` and ``d~ = d - d_ff``):

    e'   = u psi                        cross-track error, left positive
    psi' = (u / L) d~                   heading error
    d~'  = (d~_cmd - d~) / tau          first-order steering lag                                  (L1)

Discretised with a zero-order hold over the control period, x = [e, psi, d~] and the gain K minimises
sum(x' Q x + r d~_cmd^2) (discrete Riccati equation, solved by iteration and cached per speed, direction and
heading weight). The rear-axle error model (L1) is the same forward and in reverse; what differs is the cutter
(``c`` ahead of the rear axle on the body): in reverse it trails and its cross-track error is ``e - c psi``,
so heading towards the path first moves it further out. Where the path curves, the feed-forward takes most of
the steering range and a reverse S-shift (right after a cusp) drives the steering into its limit; coming out
of it the trailing cutter overshoots into the swath unless the heading is damped more. So in reverse the
heading weight is scheduled on the curvature near the rear axle (``curve_window`` behind and ahead):

    q_psi(reverse) = q_psi + w (q_psi_reverse - q_psi),
    w = min(1, max |d_ff| over the window / (curve_full * delta_max)), in steps of 0.2             (L3)

On a straight reverse line (w = 0) the weights, and so the rear axle's response, are those of forward driving;
the heavier heading weight everywhere would put a slow pole (about sqrt(q_e / q_psi_reverse) = 0.5 /m) into
every reverse line acquisition. The command is

    delta_cmd = s * (d_ff(s_ahead) - K x),   e clipped to +-e_sat so that far from the path it
                                               approaches at a bounded angle                      (L2)

with the feed-forward taken ``u * tau`` ahead (preview over the steering lag). The loop delay is modelled
twice: the steering lag is a state of the model (its value comes from the estimator's actuator model of the
commands sent) and ``models_delay`` makes the pose estimator extrapolate each GNSS fix over the known latency
with the commands sent since it was measured (a Smith-predictor-style state extrapolation). Because that
prediction is good, each fix is blended in with ``fix_gain`` = 0.3 instead of replacing the pose (a fixed-gain
observer), which filters the fixes' white noise; the slow drift passes through (nothing on board can see it).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from onboard_agent.control.base import PathRef, VehicleState, clamp, travel_yaw
from onboard_agent.control.path import wrap_angle


def _expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a Taylor series (small, well-scaled matrices)."""
    norm = float(np.max(np.sum(np.abs(m), axis=1)))
    k = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    a = m / (2**k)
    result = np.eye(len(m))
    term = np.eye(len(m))
    for n in range(1, 14):
        term = term @ a / n
        result = result + term
    for _ in range(k):
        result = result @ result
    return result


def discrete_model(u: float, wheelbase: float, tau: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of (L1) at speed ``u``."""
    a = np.array([[0.0, u, 0.0], [0.0, 0.0, u / wheelbase], [0.0, 0.0, -1.0 / tau]])
    b = np.array([[0.0], [0.0], [1.0 / tau]])
    m = np.zeros((4, 4))
    m[:3, :3] = a
    m[:3, 3:] = b
    em = _expm(m * dt)
    return em[:3, :3], em[:3, 3:]


def dlqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float, iters: int = 5000) -> np.ndarray:
    """Gain of the infinite-horizon discrete LQR by Riccati iteration."""
    p = q.copy()
    for _ in range(iters):
        bp = b.T @ p
        k = np.linalg.solve(r + bp @ b, bp @ a)
        p_next = q + a.T @ p @ (a - b @ k)
        if np.max(np.abs(p_next - p)) < 1e-10 * max(1.0, float(np.max(np.abs(p)))):
            p = p_next
            break
        p = p_next
    bp = b.T @ p
    return np.linalg.solve(r + bp @ b, bp @ a).ravel()


@functools.lru_cache(maxsize=256)
def _gain(
    u: float, wheelbase: float, tau: float, dt: float, q_e: float, q_psi: float, q_d: float, r: float
) -> tuple[float, float, float]:
    a, b = discrete_model(u, wheelbase, tau, dt)
    k = dlqr(a, b, np.diag([q_e, q_psi, q_d]), r)
    return float(k[0]), float(k[1]), float(k[2])


@dataclass
class LqrDelayController:
    wheelbase: float = 1.6
    max_steer: float = math.radians(30.0)
    steer_tau: float = 0.15
    control_dt: float = 0.05
    q_e: float = 1.0 / 0.05**2  # weight of 5 cm cross-track error
    q_psi: float = 1.0 / math.radians(3.0) ** 2  # forward, and in reverse on straight lines
    q_psi_reverse: float = 1.0 / math.radians(1.5) ** 2  # in reverse where the path curves (L3)
    curve_window: tuple[float, float] = (0.5, 1.5)  # m of path behind and ahead of the rear axle (L3)
    curve_full: float = 0.5  # share of the steering range the feed-forward takes for the full weight (L3)
    q_delta: float = 0.0
    r: float = 1.0 / math.radians(15.0) ** 2
    e_sat: float = 0.5  # m
    name: str = "lqr"
    supports_reverse: bool = True
    models_delay: bool = True
    fix_gain: float = 0.3
    _gains: dict[tuple[int, int, int], tuple[float, float, float]] = field(default_factory=dict, repr=False)

    def reset(self) -> None:
        pass

    def gain(self, u: float, direction: int = 1, curve: float = 0.0) -> tuple[float, float, float]:
        """Gain at speed ``u``; in reverse ``curve`` in [0, 1] is the curve weight ``w`` of (L3)."""
        steps = round(min(max(curve, 0.0), 1.0) * 5) if direction < 0 else 0  # w in steps of 0.2
        key = (max(2, round(u * 10)), direction, steps)  # 0.1 m/s buckets, at least 0.2 m/s
        if key not in self._gains:
            q_psi = self.q_psi + steps / 5 * (self.q_psi_reverse - self.q_psi)
            self._gains[key] = _gain(
                key[0] / 10.0,
                self.wheelbase,
                self.steer_tau,
                self.control_dt,
                self.q_e,
                q_psi,
                self.q_delta,
                self.r,
            )
        return self._gains[key]

    def curve_weight(self, ref: PathRef, s_foot: float) -> float:
        """``w`` of (L3): the largest feed-forward steering near ``s_foot`` as a share of ``curve_full``."""
        back, ahead = self.curve_window
        n = 8
        kappa = max(abs(ref.path.curvature_at(s_foot - back + i * (back + ahead) / n)) for i in range(n + 1))
        return min(1.0, math.atan(self.wheelbase * kappa) / (self.curve_full * self.max_steer))

    def steer(self, state: VehicleState, ref: PathRef, dt: float) -> tuple[float, float]:
        s = ref.direction
        p = ref.project(state.x, state.y)
        u = max(abs(state.v), abs(ref.speed))
        psi = wrap_angle(travel_yaw(state.yaw, s) - p.heading)
        kappa = ref.path.curvature_at(p.s + u * self.steer_tau)
        d_ff = math.atan(self.wheelbase * kappa)
        d_tilde = s * state.steer - math.atan(self.wheelbase * p.curvature)
        k_e, k_psi, k_d = self.gain(u, s, self.curve_weight(ref, p.s) if s < 0 else 0.0)
        e = clamp(p.e, self.e_sat)
        cmd = d_ff - (k_e * e + k_psi * psi + k_d * d_tilde)
        return clamp(s * cmd, self.max_steer), ref.speed
