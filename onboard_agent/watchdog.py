"""A deadline watchdog driven by a clock you pass in: the paper's handshake.

Zhou, Zhu and Yang (section II.3, interface 4) give the mower's controller a *handshake communication
interface* "used to judge whether the industrial computer crashes or not and executes the corresponding
exception handling actions". The same idea appears at every level of the onboard agent:

- each motor drive watches the controller's CANopen heartbeat and quick-stops when it stops
  (``onboard_agent.motors.emulator`` emulates that, ``CanDrives`` configures it);
- ``CanDrives`` watches each drive's heartbeat and reports a drive that went silent;
- the safety supervisor watches the control loop, the position fixes and the remote link.

A :class:`Watchdog` holds no thread and reads no clock: it is fed (``kick``) and asked (``expired``) with
times in seconds from one monotonic clock that the caller owns, so it runs the same in the real loop, in
the simulator (faster than real time) and in tests.
"""

from __future__ import annotations

import math


class Watchdog:
    """Expires when more than ``timeout_s`` passes without a :meth:`kick`.

    A watchdog created without ``started_at`` is *unarmed*: it never expires until its first kick (CiA 301
    heartbeat consumers behave this way, so a drive does not trip before the controller has booted). With
    ``started_at`` it is armed from that instant, as if kicked then: right for inputs that must arrive
    (a link that never spoke is as lost as one that went silent).
    """

    def __init__(self, timeout_s: float, started_at: float | None = None) -> None:
        if not (timeout_s > 0 and math.isfinite(timeout_s)):
            raise ValueError(f"watchdog timeout must be a positive number of seconds, got {timeout_s!r}")
        self.timeout_s = timeout_s
        self._last: float | None = started_at

    @property
    def armed(self) -> bool:
        return self._last is not None

    @property
    def last_kick(self) -> float | None:
        return self._last

    def kick(self, now: float) -> None:
        """Record a sign of life at ``now``. Times that go backwards are ignored."""
        if self._last is None or now >= self._last:
            self._last = now

    def age(self, now: float) -> float:
        """Seconds since the last kick (``inf`` while unarmed)."""
        if self._last is None:
            return math.inf
        return max(0.0, now - self._last)

    def expired(self, now: float) -> bool:
        """True once an armed watchdog has gone more than ``timeout_s`` without a kick."""
        return self._last is not None and now - self._last > self.timeout_s

    def disarm(self) -> None:
        """Stop watching until the next kick."""
        self._last = None
