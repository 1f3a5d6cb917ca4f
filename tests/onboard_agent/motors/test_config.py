"""Scaling between vehicle and drive units, and the checks on commands and configuration."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from onboard_agent.motors import DeckHeightError, DriveSpec, MotorConfig, Role, default_drives
from onboard_agent.motors.interface import checked_deck_height

CONFIG = MotorConfig()


def test_the_default_layout_has_the_papers_nine_drives():
    drives = default_drives()
    assert len(drives) == 9
    assert [d.role for d in drives].count(Role.TRACTION) == 4
    assert {d.node_id for d in drives} == set(range(1, 10))


def test_wheel_speed_to_motor_rpm():
    # 1.5 m/s on a 0.30 m wheel is 0.796 rev/s = 47.7 rpm at the wheel, x25 at the motor
    assert CONFIG.mps_to_rpm(1.5) == pytest.approx(1193.66, abs=0.01)
    assert CONFIG.rpm_to_mps(CONFIG.mps_to_rpm(-0.7)) == pytest.approx(-0.7)
    assert CONFIG.counts_to_steering(CONFIG.steering_to_counts(math.radians(30))) == pytest.approx(
        math.radians(30), abs=1e-4
    )
    assert CONFIG.counts_to_deck(CONFIG.deck_to_counts(12.3)) == pytest.approx(12.3)


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_deck_height_is_accepted_exactly_within_8_to_30_cm(height):
    if 8.0 <= height <= 30.0:
        assert checked_deck_height(height, CONFIG) == height
    else:
        with pytest.raises(DeckHeightError, match="from 8 to 30 cm"):
            checked_deck_height(height, CONFIG)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"drives": (*default_drives()[:8], DriveSpec(1, "dup", Role.BLADE_CLUTCH))}, "unique"),
        ({"drives": default_drives()[1:]}, "exactly 4 traction"),
        ({"controller_node_id": 5}, "controller"),
        ({"deck_min_cm": 30, "deck_max_cm": 8}, "deck height range"),
        ({"wheel_radius_m": 0}, "positive"),
    ],
)
def test_inconsistent_configuration_is_rejected(changes, match):
    with pytest.raises(ValueError, match=match):
        MotorConfig(**changes)
