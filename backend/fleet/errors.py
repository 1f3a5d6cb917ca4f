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


class Offline(Conflict):
    """The mower is not online: nothing was sent to it."""


class Refused(FleetError):
    """The mower answered, and said no."""


class NoAnswer(FleetError):
    """The mower did not answer in time."""


class BadAnswer(FleetError):
    """The mower answered something that cannot be read."""


class LinkDown(FleetError):
    """The fleet link is not running."""


class ChangingHands(FleetError):
    """The mower is between two backend replicas (one's lease lapsed, the next has not taken it yet)."""


# the kinds by name, as one replica tells another why the mower's owner refused (backend/fleet/replica.py)
KINDS: dict[str, type[FleetError]] = {
    cls.__name__: cls
    for cls in (FleetError, NotFound, Conflict, Refused, NoAnswer, BadAnswer, LinkDown, ChangingHands)
}


def kind_name(exc: FleetError) -> str:
    """The name of the kind `exc` is (a kind not listed in KINDS: its nearest listed base class)."""
    return next(c.__name__ for c in type(exc).__mro__ if KINDS.get(c.__name__) is c)


def from_kind(kind: str, message: str) -> FleetError:
    """The error another replica named; a kind it named that is not known here: a bad answer."""
    return KINDS.get(kind, BadAnswer)(message)
