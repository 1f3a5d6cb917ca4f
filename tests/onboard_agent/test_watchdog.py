"""The handshake watchdog expires on silence and only on silence."""

from __future__ import annotations

import math

import pytest

from onboard_agent.watchdog import Watchdog


def test_unarmed_watchdog_waits_for_the_first_sign_of_life():
    dog = Watchdog(0.2)
    assert not dog.armed and not dog.expired(100.0) and dog.age(100.0) == math.inf
    dog.kick(100.0)
    assert not dog.expired(100.19)
    assert dog.expired(100.21)


def test_armed_watchdog_expires_if_nothing_ever_arrives():
    dog = Watchdog(3.0, started_at=10.0)
    assert not dog.expired(13.0)
    assert dog.expired(13.01)
    assert dog.age(13.5) == pytest.approx(3.5)


def test_kicks_keep_it_alive_and_late_kicks_do_not_rewind_it():
    dog = Watchdog(0.2, started_at=0.0)
    for i in range(1, 50):
        dog.kick(i * 0.1)
        assert not dog.expired(i * 0.1 + 0.15)
    dog.kick(1.0)  # an old timestamp arriving late
    assert dog.last_kick == pytest.approx(4.9)
    dog.disarm()
    assert not dog.expired(1000.0)


@pytest.mark.parametrize("timeout", [0.0, -1.0, math.inf, math.nan])
def test_timeout_must_be_a_positive_finite_number(timeout):
    with pytest.raises(ValueError, match="positive"):
        Watchdog(timeout)
