"""Speed scheduling along a leg: as fast as the steering can follow the path's curvature.

On a grid along the leg (``ds``), the speed limit is the smallest of

    v_nom,   sqrt(a_lat / |kappa|),   margin * rate_max / |d delta_ff / ds|,   delta_ff = atan(L kappa)   (S1)

(the last: the feed-forward steering angle changes with arc length, so at speed ``v`` it changes at
``v |d delta_ff / ds|`` rad/s, which must stay within the actuator's rate limit, with margin for the lag and
the feedback). A backward pass then bounds the deceleration so every limit, and a stop at the leg's end
(a cusp or the end of the plan), is reached in time:

    v(s) <= sqrt(v(s + ds)^2 + 2 a_dec ds),    v(end) = v_creep                                           (S2)
"""

from __future__ import annotations

import math

import numpy as np

from onboard_agent.control.path import LegPath


class SpeedProfile:
    def __init__(
        self,
        path: LegPath,
        v_nom: float,
        *,
        wheelbase: float,
        steer_rate: float,
        decel: float,
        creep: float,
        a_lat: float = 1.0,
        rate_margin: float = 0.5,
        v_min: float = 0.3,
        ds: float = 0.1,
    ) -> None:
        self.ds = ds
        n = max(2, math.ceil(path.total / ds) + 1)
        s = np.linspace(0.0, path.total, n)
        self.ds = float(s[1] - s[0]) if n > 1 else ds
        edges = np.clip(np.searchsorted(path.s0, s, side="right") - 1, 0, path.n_edges - 1)
        kappa = path.edge_curvature[edges]
        delta = np.arctan(wheelbase * kappa)
        rate = np.abs(np.gradient(delta, self.ds)) if n > 2 else np.zeros(n)
        v = np.full(n, v_nom)
        with np.errstate(divide="ignore"):
            v = np.minimum(v, np.sqrt(a_lat / np.maximum(np.abs(kappa), 1e-9)))
            v = np.minimum(v, rate_margin * steer_rate / np.maximum(rate, 1e-9))
        v = np.maximum(v, min(v_min, v_nom))  # (S1)
        v[-1] = creep
        for i in range(n - 2, -1, -1):  # (S2)
            v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * decel * self.ds))
        self.s = s
        self.v = v

    def at(self, s: float) -> float:
        """Speed limit at arc length ``s`` (the creep speed past the end)."""
        return float(np.interp(s, self.s, self.v))
