"""Why a fleet operation cannot be done: one class per kind of refusal.

The domain says what went wrong; the API alone decides which HTTP status each kind is answered with
(`backend/api/errors.py`, see docs/ARCHITECTURE.md).
"""

from __future__ import annotations


class FleetError(Exception):
    """A fleet operation that cannot be done; `message` says why, for the user."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class NotFound(FleetError):
    """No such mission or mower."""


class Conflict(FleetError):
    """The mission's or the mower's state does not allow it now (not pending, not approved, offline)."""


class Refused(FleetError):
    """The mower answered, and said no."""


class NoAnswer(FleetError):
    """The mower did not answer in time."""


class BadAnswer(FleetError):
    """The mower answered something that cannot be read."""


class LinkDown(FleetError):
    """The fleet link is not running."""
