"""The safety supervisor halts traction and blade for each reason, says why, and clears per its policy."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import MultiPolygon, Point, Polygon

from backend.planning.sample_fields import paper_field
from onboard_agent.motors import SimulatedDrives
from onboard_agent.safety import Action, PathError, Reason, SafetyConfig, SafetyInputs, SafetySupervisor

PERIOD = 0.02
FIELD = paper_field()


def healthy(now: float, **changes) -> SafetyInputs:
    base = SafetyInputs(
        fix_quality=4,
        last_fix_time=now,
        obstacle_distance_m=None,
        last_radar_time=now,
        last_link_time=now,
        last_loop_tick=now,
        position=(50.0, 20.0),
        heading_rad=0.0,
        estop=False,
    )
    return replace(base, **changes)


def supervisor(**config) -> SafetySupervisor:
    return SafetySupervisor(SafetyConfig(loop_period_s=PERIOD, **config), field_polygon=FIELD)


def run(sup: SafetySupervisor, start: float, stop: float, make) -> list:
    """Call update every control period from ``start`` to ``stop``, inputs from ``make(now)``."""
    decisions = []
    steps = round((stop - start) / PERIOD)
    for i in range(steps + 1):
        now = start + i * PERIOD
        decisions.append(sup.update(now, make(now)))
    return decisions


def test_healthy_inputs_let_the_mower_run_unrestricted():
    sup = supervisor()
    decision = run(sup, 0.0, 2.0, healthy)[-1]
    assert decision.action is Action.RUN
    assert decision.speed_limit_mps is None
    assert decision.blade_allowed and decision.autonomy_allowed
    assert decision.findings == ()


# A fault that begins at t=1.0 s; each returns the inputs at `now` and the instant the halt is due (the
# fault itself, or the moment a time threshold is crossed).
FAULTS = {
    Reason.NO_RTK_FIX: (lambda now: healthy(now, fix_quality=5 if now >= 1.0 else 4), 1.0),
    Reason.STALE_POSITION: (lambda now: healthy(now, last_fix_time=min(now, 1.0)), 1.5),
    Reason.OBSTACLE: (lambda now: healthy(now, obstacle_distance_m=1.5 if now >= 1.0 else None), 1.0),
    Reason.LINK_LOST: (lambda now: healthy(now, last_link_time=min(now, 1.0)), 4.0),
    Reason.RADAR_STALE: (lambda now: healthy(now, last_radar_time=min(now, 1.0)), 1.5),
    Reason.LOOP_OVERRUN: (lambda now: healthy(now, last_loop_tick=min(now, 1.0)), 1.0 + 3 * PERIOD),
    Reason.DRIVE_FAULT: (
        lambda now: healthy(now, drive_faults=("steering: fault",) if now >= 1.0 else ()),
        1.0,
    ),
    Reason.OUTSIDE_FIELD: (
        lambda now: healthy(now, position=(-5.0, 20.0) if now >= 1.0 else (50.0, 20.0)),
        1.0,
    ),
    Reason.EMERGENCY_STOP: (lambda now: healthy(now, estop=now >= 1.0), 1.0),
}


@pytest.mark.parametrize("reason", list(FAULTS), ids=str)
def test_each_fault_halts_within_one_control_period_and_says_why(reason):
    make, due = FAULTS[reason]
    sup = supervisor()
    # A control loop whose ticks do not line up with the fault onset.
    start = 0.0137
    decisions = run(sup, start, due + 1.0, make)
    first_halt = next(d for d in decisions if d.halted)
    assert first_halt.now >= due - 1e-9, "halted before the fault"
    assert first_halt.now - due <= PERIOD + 1e-9, (
        "the stop came later than one control period after the fault"
    )
    assert first_halt.speed_limit_mps == 0.0 and not first_halt.blade_allowed
    assert first_halt.reasons[0] is reason
    assert reason in first_halt.raised
    assert first_halt.findings[0].message and first_halt.message != "all clear"
    assert all(d.halted for d in decisions if d.now >= first_halt.now), "the halt did not hold"


def test_stale_position_message_gives_the_age_of_the_fix():
    sup = supervisor()
    sup.update(0.0, healthy(0.0))
    decision = sup.update(0.8, healthy(0.8, last_fix_time=0.0))
    assert decision.reasons == (Reason.STALE_POSITION,)
    assert "0.80 s" in decision.message


def test_a_regained_fix_must_hold_before_autonomy_resumes():
    sup = supervisor(fix_clear_s=1.0)

    def fix_drops_then_flickers(now: float) -> SafetyInputs:
        if 1.0 <= now < 2.0 or 2.5 <= now < 2.6:
            return healthy(now, fix_quality=5)
        return healthy(now)

    by_time = {round(d.now, 2): d for d in run(sup, 0.0, 5.0, fix_drops_then_flickers)}
    assert by_time[1.0].halted
    assert by_time[2.4].halted, "cleared after 0.4 s of RTK fixed: not debounced"
    assert by_time[3.5].halted, "the flicker at 2.5 s should have restarted the debounce"
    assert by_time[3.62].action is Action.RUN


def test_obstacle_zones_slow_then_stop_with_hysteresis():
    sup = supervisor(obstacle_clear_s=0.0)
    assert sup.update(0.0, healthy(0.0, obstacle_distance_m=8.0)).action is Action.RUN

    slow = sup.update(0.1, healthy(0.1, obstacle_distance_m=4.0))
    assert slow.action is Action.SLOW and slow.reasons == (Reason.OBSTACLE_NEAR,)
    assert slow.speed_limit_mps == pytest.approx(0.5)
    assert slow.blade_allowed and slow.autonomy_allowed

    assert sup.update(0.2, healthy(0.2, obstacle_distance_m=1.9)).halted
    assert sup.update(0.3, healthy(0.3, obstacle_distance_m=2.3)).halted, "no hysteresis above the stop line"
    after = sup.update(0.4, healthy(0.4, obstacle_distance_m=2.8))
    assert after.action is Action.SLOW and Reason.OBSTACLE in after.cleared
    assert sup.update(0.5, healthy(0.5, obstacle_distance_m=None)).action is Action.RUN


def test_obstacle_gone_clears_automatically_after_its_debounce():
    sup = supervisor(obstacle_clear_s=1.0)
    sup.update(0.0, healthy(0.0, obstacle_distance_m=1.0))
    assert sup.update(0.5, healthy(0.5)).halted
    assert sup.update(1.4, healthy(1.4)).halted, "cleared before the obstacle had been gone for 1 s"
    assert sup.update(1.5, healthy(1.5)).action is Action.RUN


@pytest.mark.parametrize(
    ("reason", "fault", "fixed"),
    [
        (Reason.LINK_LOST, {"last_link_time": 0.0}, {}),
        (Reason.OUTSIDE_FIELD, {"position": (-5.0, 20.0)}, {}),
        (Reason.DRIVE_FAULT, {"drive_faults": ("traction_fl (node 1): fault 0x2310",)}, {}),
    ],
    ids=str,
)
def test_link_loss_and_leaving_the_field_need_an_explicit_resume(reason, fault, fixed):
    sup = supervisor()
    sup.update(0.0, healthy(0.0))
    assert sup.update(3.5, healthy(3.5, **fault)).reasons == (reason,)
    assert sup.resume() == (reason,), "resume must not clear a reason whose condition is still there"

    back = sup.update(3.6, healthy(3.6, **fixed))
    assert back.halted, "cleared by itself although it needs a resume"
    assert back.awaiting_operator == (reason,)
    assert sup.update(10.0, healthy(10.0)).halted

    assert sup.resume() == ()
    resumed = sup.update(10.02, healthy(10.02))
    assert resumed.action is Action.RUN and reason in resumed.cleared


def test_emergency_stop_is_latched_until_reset_with_the_button_released():
    sup = supervisor()
    sup.update(0.0, healthy(0.0))
    assert sup.update(0.1, healthy(0.1, estop=True)).reasons == (Reason.EMERGENCY_STOP,)
    assert sup.update(0.2, healthy(0.2)).halted, "e-stop cleared on release without a reset"
    assert sup.resume() == (Reason.EMERGENCY_STOP,), "a mission resume must not clear an e-stop"
    assert sup.update(5.0, healthy(5.0)).halted
    assert sup.reset_estop(estop_pressed=True) is False
    assert sup.reset_estop(estop_pressed=False) is True
    assert sup.update(5.02, healthy(5.02)).action is Action.RUN


def test_remote_emergency_stop_command_latches_too():
    sup = supervisor()
    sup.update(0.0, healthy(0.0))
    sup.emergency_stop("operator pressed STOP")
    decision = sup.update(0.02, healthy(0.02))
    assert decision.reasons == (Reason.EMERGENCY_STOP,)
    assert "operator pressed STOP" in decision.message
    assert sup.update(0.5, healthy(0.5)).halted
    sup.reset_estop(estop_pressed=False)
    assert not sup.update(0.52, healthy(0.52)).halted


def test_loop_overrun_needs_more_than_three_missed_periods():
    sup = supervisor(loop_clear_s=0.0)
    sup.update(0.0, healthy(0.0))
    assert not sup.update(1.0, healthy(1.0, last_loop_tick=1.0 - 2.5 * PERIOD)).halted
    late = sup.update(1.1, healthy(1.1, last_loop_tick=1.1 - 3.5 * PERIOD))
    assert late.reasons == (Reason.LOOP_OVERRUN,)
    assert "3.5 periods" in late.message
    assert not sup.update(1.2, healthy(1.2)).halted


def test_a_deck_reaching_out_of_the_field_halts_although_the_pose_point_is_inside():
    square = Polygon([(0, 0), (100, 0), (100, 100), (0, 100)])
    sup = SafetySupervisor(SafetyConfig(field_margin_m=0.5, footprint_front_m=2.2), field_polygon=square)
    sup.update(0.0, healthy(0.0))
    # Rear axle 1 m inside the east edge, facing east: the front of the deck is 1.2 m outside.
    decision = sup.update(0.1, healthy(0.1, position=(99.0, 50.0), heading_rad=0.0))
    assert decision.reasons == (Reason.OUTSIDE_FIELD,)
    assert "reaching out of" in decision.message
    # Facing north along the edge, the half width (1.2 m) reaches 0.2 m out: within the 0.5 m margin.
    other = SafetySupervisor(SafetyConfig(field_margin_m=0.5), field_polygon=square)
    assert not other.update(0.0, healthy(0.0, position=(99.0, 50.0), heading_rad=math.pi / 2)).halted


def test_inputs_that_never_arrived_count_as_lost():
    sup = supervisor()
    nothing = SafetyInputs()
    decision = sup.update(0.0, nothing)
    assert decision.halted and Reason.NO_RTK_FIX in decision.reasons
    later = sup.update(3.5, nothing)
    assert {Reason.STALE_POSITION, Reason.LINK_LOST, Reason.LOOP_OVERRUN, Reason.RADAR_STALE} <= set(
        later.reasons
    )


def test_a_mower_without_radar_can_switch_the_radar_watch_off():
    for timeout, halted in ((0.5, True), (None, False)):
        sup = SafetySupervisor(SafetyConfig(radar_timeout_s=timeout), field_polygon=FIELD)
        sup.update(0.0, healthy(0.0, last_radar_time=None))
        assert sup.update(5.0, healthy(5.0, last_radar_time=None)).halted is halted


def test_bad_configuration_and_field_are_rejected():
    with pytest.raises(ValueError, match="obstacle_slow_m"):
        SafetyConfig(obstacle_stop_m=5.0, obstacle_slow_m=2.0)
    with pytest.raises(ValueError, match="link_timeout_s"):
        SafetyConfig(link_timeout_s=0)
    with pytest.raises(ValueError, match="field polygon"):
        SafetySupervisor(field_polygon=Polygon([(0, 0), (1, 1), (1, 0), (0, 1)]))


_step = st.fixed_dictionaries(
    {
        "dt": st.sampled_from([0.01, PERIOD, 0.05, 0.3, 1.0]),
        "fix_quality": st.sampled_from([0, 1, 2, 4, 4, 4, 5]),
        "fix_age": st.sampled_from([0.0, 0.1, 0.6, 2.0]),
        "obstacle": st.one_of(st.none(), st.floats(0.0, 10.0)),
        "link_age": st.sampled_from([0.0, 1.0, 3.5]),
        "loop_age": st.sampled_from([0.0, PERIOD, 4 * PERIOD]),
        "x": st.sampled_from([50.0, 149.0, -3.0]),
        "estop": st.booleans(),
        "drive_fault": st.booleans(),
        "resume": st.booleans(),
    }
)


@settings(max_examples=150, deadline=None)
@given(st.lists(_step, min_size=1, max_size=40))
def test_a_present_fault_always_halts_whatever_came_before(steps):
    sup = supervisor()
    now = 0.0
    heard = {"fix": -math.inf, "link": -math.inf, "loop": -math.inf}  # signs of life never go back in time
    for s in steps:
        now += s["dt"]
        heard["fix"] = max(heard["fix"], now - s["fix_age"])
        heard["link"] = max(heard["link"], now - s["link_age"])
        heard["loop"] = max(heard["loop"], now - s["loop_age"])
        if s["resume"]:
            sup.resume()
            sup.reset_estop(estop_pressed=s["estop"])
        inputs = healthy(
            now,
            fix_quality=s["fix_quality"],
            last_fix_time=heard["fix"],
            obstacle_distance_m=s["obstacle"],
            last_link_time=heard["link"],
            last_loop_tick=heard["loop"],
            position=(s["x"], 10.0),
            heading_rad=None,
            estop=s["estop"],
            drive_faults=("steering: fault",) if s["drive_fault"] else (),
        )
        decision = sup.update(now, inputs)
        fault_present = (
            s["fix_quality"] != 4
            or now - heard["fix"] > 0.5
            or (s["obstacle"] is not None and s["obstacle"] < 2.0)
            or now - heard["link"] > 3.0
            or now - heard["loop"] > 3 * PERIOD
            or s["x"] < -0.5
            or s["estop"]
            or s["drive_fault"]
        )
        if fault_present:
            assert decision.halted and decision.speed_limit_mps == 0.0
        assert decision.halted == (not decision.autonomy_allowed)
        assert decision.halted == any(f.action is Action.HALT for f in decision.findings)


def control_cycle(sup: SafetySupervisor, drives: SimulatedDrives, now: float, inputs: SafetyInputs) -> None:
    """The agent's cycle as the safety module's docstring prescribes it."""
    decision = sup.update(now, inputs)
    if decision.emergency:
        drives.quick_stop()
    elif decision.halted:
        drives.stop()
    else:
        drives.set_wheel_speeds(decision.limit_wheel_speeds([1.5, 1.6, 1.45, 1.55]))
        drives.set_blade(decision.blade_allowed)
    drives.heartbeat(now)


@pytest.mark.parametrize("reason", [Reason.OBSTACLE, Reason.EMERGENCY_STOP, Reason.STALE_POSITION], ids=str)
def test_motors_are_stopped_within_one_control_period_of_the_fault(reason):
    make, due = FAULTS[reason]
    sup, drives = supervisor(), SimulatedDrives()
    drives.start()
    now, stopped_at = 0.0031, None
    while now < due + 1.0:
        control_cycle(sup, drives, now, make(now))
        status = drives.status()
        if now < due:
            assert status.wheel_speeds_mps[1] == pytest.approx(1.6) and status.blade_on
        elif stopped_at is None and status.wheel_speeds_mps == (0.0, 0.0, 0.0, 0.0) and not status.blade_on:
            stopped_at = now
        now += PERIOD
    assert stopped_at is not None and stopped_at - due <= PERIOD + 1e-9
    assert drives.status().ready is (reason is not Reason.EMERGENCY_STOP), "e-stop must quick-stop the drives"


def test_slowing_down_keeps_the_ratio_between_the_wheels():
    sup, drives = supervisor(), SimulatedDrives()
    drives.start()
    control_cycle(sup, drives, 0.0, healthy(0.0, obstacle_distance_m=3.0))
    fl, fr, rl, rr = drives.status().wheel_speeds_mps
    assert max(fl, fr, rl, rr) == pytest.approx(0.5)
    assert fr / fl == pytest.approx(1.6 / 1.5) and rr / rl == pytest.approx(1.55 / 1.45)


# -- the geofence: every exclusion zone at any size, the whole body outline, braking look-ahead -----------

SQUARE = [(0, 0), (100, 0), (100, 100), (0, 100)]


def tree(x: float, y: float, diameter: float) -> list[tuple[float, float]]:
    return list(Point(x, y).buffer(diameter / 2.0, quad_segs=8).exterior.coords)


@pytest.mark.parametrize("diameter", [0.3, 0.8, 3.0])
def test_an_exclusion_zone_of_any_size_stops_a_body_that_touches_it(diameter):
    field = Polygon(SQUARE, [tree(50.0, 50.0, diameter)])
    sup = SafetySupervisor(SafetyConfig(field_margin_m=0.5), field_polygon=field)
    sup.update(0.0, healthy(0.0, position=(30.0, 50.0)))
    # rear axle 1.5 m short of the tree, facing it: the default body reaches 2.2 m ahead, over the tree
    decision = sup.update(0.1, healthy(0.1, position=(50.0 - diameter / 2 - 1.5, 50.0), heading_rad=0.0))
    assert decision.reasons == (Reason.OUTSIDE_FIELD,)
    assert "exclusion zone" in decision.message
    # beside the tree with 10 cm to spare on the left: free
    beside = healthy(0.2, position=(49.0, 50.0 - diameter / 2 - 1.3), heading_rad=0.0)
    other = SafetySupervisor(SafetyConfig(field_margin_m=0.5), field_polygon=field)
    assert not other.update(0.2, beside).halted


def test_the_body_outline_is_a_parameter_in_the_vehicle_frame():
    field = Polygon(SQUARE, [tree(50.0, 50.0, 0.3)])
    pose = healthy(0.0, position=(48.0, 50.0), heading_rad=0.0)  # rear axle 1.85 m short of the tree
    short = [(-0.3, -0.6), (1.5, -0.6), (1.5, 0.6), (-0.3, 0.6)]  # corners
    assert not SafetySupervisor(field_polygon=field, body_outline=short).update(0.0, pose).halted
    long = Polygon([(-0.3, -0.6), (2.0, -0.6), (2.0, 0.6), (-0.3, 0.6)])  # or a shapely Polygon
    assert SafetySupervisor(field_polygon=field, body_outline=long).update(0.0, pose).halted
    # a reverse-facing mower: the body trails, so the same pose facing west is clear of the tree
    facing_away = replace(pose, heading_rad=math.pi)
    assert not SafetySupervisor(field_polygon=field, body_outline=long).update(0.0, facing_away).halted
    with pytest.raises(ValueError, match="body outline"):
        SafetySupervisor(body_outline=[(0, 0), (1, 0)])


def test_a_mower_stops_before_its_body_would_touch_a_zone_not_when_it_does():
    field = Polygon(SQUARE, [tree(50.0, 50.0, 0.3)])
    body = [(-0.3, -0.6), (1.1, -0.6), (1.1, 0.6), (-0.3, 0.6)]
    # body front 0.5 m short of the tree: standing, nothing to fear; at 1.5 m/s it needs 1.4 m to stop
    pose = healthy(0.0, position=(50.0 - 0.15 - 0.5 - 1.1, 50.0), heading_rad=0.0)
    assert not SafetySupervisor(field_polygon=field, body_outline=body).update(0.0, pose).halted
    fast = SafetySupervisor(field_polygon=field, body_outline=body).update(0.0, replace(pose, speed_mps=1.5))
    assert fast.halted and "would touch an exclusion zone" in fast.message
    # the tree 1 m ahead of the body and 0.5 m right of its axis: braking on a 3 m arc to the left misses it
    ahead = replace(pose, position=(50.0 - 2.25, 50.5), speed_mps=1.5)
    assert SafetySupervisor(field_polygon=field, body_outline=body).update(0.0, ahead).halted
    away = replace(ahead, curvature=1 / 3.0)
    assert not SafetySupervisor(field_polygon=field, body_outline=body).update(0.0, away).halted
    # in reverse towards it (heading away from it, speed negative)
    back = replace(pose, position=(50.0 + 0.15 + 0.5 + 0.3, 50.0), heading_rad=0.0, speed_mps=-1.0)
    assert SafetySupervisor(field_polygon=field, body_outline=body).update(0.0, back).halted


def test_each_part_of_a_multi_part_field_keeps_its_margin_and_its_zones():
    west = Polygon([(0, 0), (40, 0), (40, 40), (0, 40)], [tree(20.0, 20.0, 0.3)])
    east = Polygon([(60, 0), (100, 0), (100, 40), (60, 40)], [tree(80.0, 20.0, 0.3)])
    arrow = [(0, -0.5), (1, 0), (0, 0.5)]
    for x in (19.5, 79.5):
        sup = SafetySupervisor(field_polygon=MultiPolygon([west, east]), body_outline=arrow)
        assert sup.update(0.0, healthy(0.0, position=(x, 20.0), heading_rad=0.0)).halted
    sup = SafetySupervisor(field_polygon=MultiPolygon([west, east]), body_outline=arrow)
    assert sup.update(0.0, healthy(0.0, position=(39.9, 20.0), heading_rad=math.pi / 2)).reasons == ()
    assert sup.update(0.1, healthy(0.1, position=(50.0, 20.0), heading_rad=math.pi / 2)).halted


# -- off the path --------------------------------------------------------------------------------------


def test_off_path_halts_past_the_cross_track_or_heading_limit_and_resumes_once_back():
    sup = supervisor()
    on = PathError(cross_track_m=0.1, heading_rad=math.radians(5))
    assert not sup.update(0.0, healthy(0.0, path_error=on)).halted
    off = sup.update(0.02, healthy(0.02, path_error=PathError(cross_track_m=-0.35, heading_rad=0.0)))
    assert off.halted and off.reasons == (Reason.OFF_PATH,) and off.raised == (Reason.OFF_PATH,)
    assert "0.35 m off the plan on a work pass (limit 0.30 m)" in off.message
    # still off: a resume is refused; back within the limits: still halted until the operator resumes
    assert sup.resume() == (Reason.OFF_PATH,)
    assert sup.update(0.04, healthy(0.04, path_error=on)).halted
    assert sup.resume() == ()
    assert not sup.update(0.06, healthy(0.06, path_error=on)).halted
    # the heading alone
    askew = sup.update(0.08, healthy(0.08, path_error=PathError(0.0, math.radians(30))))
    assert askew.halted and "heading 30 deg off" in askew.message


def test_turns_have_the_wider_stated_limits():
    config = SafetyConfig()
    assert (config.off_path_m, config.off_path_turn_m) == (0.3, 1.0)
    sup = supervisor()
    assert not sup.update(0.0, healthy(0.0, path_error=PathError(0.5, math.radians(40), in_turn=True))).halted
    sup = supervisor(off_path_turn_m=0.4)  # a tighter stated limit
    assert sup.update(0.0, healthy(0.0, path_error=PathError(0.5, 0.0, in_turn=True))).halted
