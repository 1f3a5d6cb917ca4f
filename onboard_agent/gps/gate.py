"""Gating autonomy on RTK-fixed GNSS: GGA quality 4, debounced, and fresh.

Autonomy is allowed once ``confirm`` consecutive fixes have quality 4 (RTK fixed); one fix of any other
quality (5 float, 1 autonomous, 0 invalid) withdraws it at once, and so does silence longer
than ``max_age_s``.
"""

from __future__ import annotations

RTK_FIXED = 4


class FixGate:
    def __init__(self, confirm: int = 5, max_age_s: float = 0.6, required_quality: int = RTK_FIXED) -> None:
        if confirm < 1:
            raise ValueError("confirm must be at least 1")
        self.confirm = confirm
        self.max_age_s = max_age_s
        self.required_quality = required_quality
        self._good = 0
        self._last_t: float | None = None

    def update(self, t: float, quality: int) -> bool:
        """Record a fix's quality at time ``t``; returns whether autonomy is now allowed."""
        self._last_t = t
        self._good = self._good + 1 if quality == self.required_quality else 0
        return self.ok(t)

    def ok(self, t: float) -> bool:
        if self._last_t is None or t - self._last_t > self.max_age_s:
            return False
        return self._good >= self.confirm

    def reason(self, t: float) -> str:
        if self._last_t is None:
            return "no GNSS fix yet"
        if t - self._last_t > self.max_age_s:
            return f"GNSS silent for {t - self._last_t:.1f} s"
        if self._good < self.confirm:
            return f"waiting for RTK fixed ({self._good}/{self.confirm} consecutive)"
        return "ok"
