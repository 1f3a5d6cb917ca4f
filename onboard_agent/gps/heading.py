"""Vehicle heading from a dual-antenna receiver (HDT) or, failing that, from the course over ground.

NMEA headings are degrees clockwise from true north; the local frame's yaw is radians counter-clockwise from
east (x). The dual-antenna heading is the body's orientation whatever the direction of travel. The course over
ground is the direction of *travel*: when reversing the body points the other way, so it is turned by pi; and
below a minimum speed it says nothing.
"""

from __future__ import annotations

import math


def yaw_from_true_heading(heading_deg: float) -> float:
    """True heading (deg, clockwise from north) to local yaw (rad, counter-clockwise from east)."""
    yaw = math.radians(90.0 - heading_deg)
    return math.atan2(math.sin(yaw), math.cos(yaw))


def true_heading_from_yaw(yaw: float) -> float:
    return (90.0 - math.degrees(yaw)) % 360.0


def yaw_from_course(cog_deg: float, direction: int) -> float:
    """Body yaw from the course over ground when moving in ``direction`` (+1 forward, -1 reverse)."""
    yaw = yaw_from_true_heading(cog_deg)
    if direction < 0:
        yaw += math.pi
    return math.atan2(math.sin(yaw), math.cos(yaw))


class HeadingSelector:
    """Prefers a fresh dual-antenna heading; else the course over ground when moving fast enough."""

    def __init__(self, max_age_s: float = 0.5, min_cog_speed: float = 0.3) -> None:
        self.max_age_s = max_age_s
        self.min_cog_speed = min_cog_speed
        self._hdt: tuple[float, float] | None = None  # (t, yaw)
        self._cog: tuple[float, float, float] | None = None  # (t, cog_deg, speed m/s)

    def on_true_heading(self, t: float, heading_deg: float) -> None:
        self._hdt = (t, yaw_from_true_heading(heading_deg))

    def on_course(self, t: float, cog_deg: float, speed: float) -> None:
        self._cog = (t, cog_deg, speed)

    def yaw(self, t: float, direction: int) -> tuple[float, str] | None:
        """``(yaw, source)`` with source ``"hdt"`` or ``"cog"``, or None when no usable heading exists."""
        if self._hdt is not None and t - self._hdt[0] <= self.max_age_s:
            return self._hdt[1], "hdt"
        cog = self._cog
        if cog is not None and t - cog[0] <= self.max_age_s and cog[2] >= self.min_cog_speed:
            return yaw_from_course(cog[1], direction), "cog"
        return None
