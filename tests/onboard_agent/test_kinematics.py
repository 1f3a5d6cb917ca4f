import math

import pytest

from onboard_agent.kinematics import AckermannGeometry

GEOM = AckermannGeometry(wheelbase=1.6, track=1.3)


def test_straight_line_gives_equal_speeds_and_zero_angles():
    w = GEOM.wheels(1.5, 0.0)
    assert (w.angle_front_left, w.angle_front_right) == (0.0, 0.0)
    assert w.speed_front_left == w.speed_front_right == w.speed_rear_left == w.speed_rear_right == 1.5


@pytest.mark.parametrize("delta_deg", [2.0, 10.0, 20.0, 30.0])
def test_ackermann_condition_cot_outer_minus_cot_inner(delta_deg):
    w = GEOM.wheels(1.0, math.radians(delta_deg))  # left turn: left wheel is inner
    inner, outer = w.angle_front_left, w.angle_front_right
    assert inner > outer > 0
    assert 1 / math.tan(outer) - 1 / math.tan(inner) == pytest.approx(GEOM.track / GEOM.wheelbase)


@pytest.mark.parametrize("delta_deg", [5.0, 15.0, 30.0])
def test_left_and_right_turns_are_mirror_images(delta_deg):
    d = math.radians(delta_deg)
    left, right = GEOM.wheels(1.2, d), GEOM.wheels(1.2, -d)
    assert right.angle_front_left == pytest.approx(-left.angle_front_right)
    assert right.angle_front_right == pytest.approx(-left.angle_front_left)
    assert right.speed_front_left == pytest.approx(left.speed_front_right)
    assert right.speed_rear_left == pytest.approx(left.speed_rear_right)


def test_reverse_flips_every_speed_and_keeps_the_angles():
    fwd, rev = GEOM.wheels(1.5, 0.3), GEOM.wheels(-1.5, 0.3)
    assert rev.angle_front_left == fwd.angle_front_left
    for name in ("speed_front_left", "speed_front_right", "speed_rear_left", "speed_rear_right"):
        assert getattr(rev, name) == pytest.approx(-getattr(fwd, name))


def test_wheel_speeds_are_proportional_to_distance_from_the_turning_centre():
    delta = math.radians(25.0)
    w = GEOM.wheels(1.0, delta)
    rc = GEOM.wheelbase / math.tan(delta)  # rear-axle centre radius, speed reference there
    omega = 1.0 / rc
    half = GEOM.track / 2
    assert w.speed_rear_left == pytest.approx(omega * (rc - half))
    assert w.speed_rear_right == pytest.approx(omega * (rc + half))
    assert w.speed_front_left == pytest.approx(omega * math.hypot(rc - half, GEOM.wheelbase))
    assert w.speed_front_right == pytest.approx(omega * math.hypot(rc + half, GEOM.wheelbase))
    # each front wheel points perpendicular to its radius from the centre (eq. 1)
    assert math.tan(w.angle_front_left) == pytest.approx(GEOM.wheelbase / (rc - half))


def test_speed_reference_ahead_of_the_rear_axle_uses_eq_2():
    g = AckermannGeometry(1.6, 1.3, ref_offset=0.8)
    delta = math.radians(20.0)
    rc = 1.6 / math.tan(delta)
    w = g.wheels(1.0, delta)
    assert w.speed_rear_left == pytest.approx((rc - 0.65) / math.hypot(rc, 0.8))


def test_out_of_range_angle_is_rejected():
    with pytest.raises(ValueError):
        GEOM.wheels(1.0, math.pi / 2)
