"""The agent's main loop against the simulated world: missions, commands, safety stops, restart resume."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest
from shapely.geometry import LineString, MultiPolygon, Point, Polygon, mapping

from backend.planning import PlanParams, plan_field
from onboard_agent.agent import AgentConfig, MissionRun, MowerAgent
from onboard_agent.motors import SimulatedDrives
from onboard_agent.radar.driver import RadarDriver
from onboard_agent.radar.emulator import RadarEmulator
from onboard_agent.safety import Reason, SafetyInputs, SafetySupervisor
from onboard_agent.sim import nmea_emit
from onboard_agent.sim.faults import SimFault
from onboard_agent.sim.reference_plans import paper_experiment_plan
from onboard_agent.sim.world import SimWorld
from onboard_agent.vehicle import RealVehicle
from protocol.geo import LocalFrame
from protocol.messages import Command, CommandName, EventKind, MissionOrder, MissionState, plan_hash
from protocol.vehicle import VehicleProfile, box

ORIGIN = (8.54, 47.37)
DT = 0.05


def make_order(mission_id=1, cut_width=1.2, radius=3.2, lines=3, length=20.0) -> MissionOrder:
    plan = paper_experiment_plan(length=length, n_lines=lines)
    plan.pop("start", None)
    path = LineString([p for f in plan["features"] for p in f["geometry"]["coordinates"]])
    field = path.buffer(4.0)  # room for the turns: the footprint stays inside
    plan.pop("field", None)
    return MissionOrder(
        mission_id=mission_id,
        origin=ORIGIN,
        field=mapping(field),
        plan=plan,
        cut_width_m=cut_width,
        min_turn_radius_m=radius,
        plan_hash=plan_hash(plan),
    )


class Recorder:
    def __init__(self):
        self.telemetry, self.events = [], []
        self.silent_since: float | None = None  # agent time the backend was last heard, if it went silent
        self.agent = None

    def link_age(self) -> float:
        return 0.0 if self.silent_since is None else self.agent.t - self.silent_since


def make_agent(tmp_path=None, recorder=None, policy="halt") -> tuple[MowerAgent, Recorder]:
    rec = recorder or Recorder()
    world = SimWorld(frame=LocalFrame(*ORIGIN), seed=1)
    agent = MowerAgent(
        AgentConfig(mower_id="m1", state_dir=tmp_path, home=ORIGIN, link_loss_policy=policy),
        motors=SimulatedDrives(),
        world=world,
        publish_telemetry=rec.telemetry.append,
        publish_event=rec.events.append,
        link_age=rec.link_age,
    )
    rec.agent = agent
    return agent, rec


def run(agent, seconds, until=None):
    for _ in range(int(seconds / DT)):
        agent.tick(DT)
        if until is not None and until():
            return True
    return False


def cmd(name, **kw):
    return Command(command=name, command_id="c", issued_by="tester", **kw)


def test_a_mission_is_driven_to_completion_with_telemetry_and_events():
    agent, rec = make_agent()
    order = make_order()
    assert agent.on_mission(order).accepted
    assert run(agent, 400, until=lambda: agent.mission is None)
    assert agent.finished.state == MissionState.completed
    codes = [e.code for e in rec.events if e.kind == EventKind.state]
    assert codes[:2] == ["accepted", "running"] and codes[-1] == "completed"
    seqs = [t.seq for t in rec.telemetry]
    assert seqs == list(range(len(seqs)))
    assert len(rec.telemetry) == pytest.approx(agent.t * 5, rel=0.02)  # 5 Hz of agent time
    cutting = [t for t in rec.telemetry if t.cutting]
    assert cutting and rec.telemetry[-1].progress == 1.0
    # the reported cutter positions lie on the plan (cm level), and those flagged cutting near its swaths
    path = LineString([p for f in order.plan["features"] for p in f["geometry"]["coordinates"]])
    feats = order.plan["features"]
    swaths = [LineString(f["geometry"]["coordinates"]) for f in feats if f["properties"]["cutting"]]
    points = [Point(t.x, t.y) for t in cutting]
    on_path = sorted(path.distance(p) for p in points)
    assert on_path[int(0.9 * len(on_path))] < 0.05
    assert max(min(s.distance(p) for s in swaths) for p in points) < 1.0


def test_missions_that_do_not_fit_are_rejected_and_the_old_one_is_kept():
    agent, _ = make_agent()
    first = make_order(1)
    assert agent.on_mission(first).accepted
    bad_hash = first.model_copy(update={"mission_id": 2, "plan_hash": "0" * 64})
    assert "hash" in agent.on_mission(bad_hash).reason
    wide = make_order(3, cut_width=2.4)
    r = agent.on_mission(wide)
    assert not r.accepted
    r = agent.on_mission(make_order(4))
    assert not r.accepted and "busy with mission 1" in r.reason
    agent.on_command(cmd(CommandName.abort))
    assert "deck cuts 1.2 m" in agent.on_mission(make_order(5, cut_width=2.4)).reason
    assert "radius" in agent.on_mission(make_order(6, radius=1.0)).reason
    assert agent.on_mission(make_order(7)).accepted
    assert agent.mission.order.mission_id == 7


def test_a_plan_checked_for_a_smaller_body_is_refused_by_the_mower_itself():
    agent, _ = make_agent()
    small = VehicleProfile(footprint=box(-0.2, 1.8, 0.7))  # narrower than this mower's 1.6 m body
    r = agent.on_mission(make_order(1).model_copy(update={"vehicle": small}))
    assert not r.accepted and "body outline" in r.reason
    assert agent.on_mission(make_order(2).model_copy(update={"vehicle": agent.profile})).accepted


def _speed(agent):
    s = agent.motors.status().wheel_speeds_mps
    return max(abs(v) for v in s)


def test_pause_stops_the_mower_and_resume_continues():
    agent, _rec = make_agent()
    agent.on_mission(make_order())
    run(agent, 10)
    assert _speed(agent) > 1.0
    assert agent.on_command(cmd(CommandName.pause)).accepted
    run(agent, 0.1)
    assert _speed(agent) == 0.0 and not agent.motors.status().blade_on
    seg = agent.mission.segment
    run(agent, 5)
    assert agent.world.vehicle.v == pytest.approx(0.0, abs=0.05)
    assert agent.on_command(cmd(CommandName.resume)).accepted
    run(agent, 5)
    assert _speed(agent) > 0.5 and agent.mission.segment >= seg


def test_losing_the_rtk_fix_stops_within_a_period_and_recovers_by_itself():
    agent, rec = make_agent()
    agent.on_mission(make_order())
    run(agent, 8)
    agent.world.set_gnss("float")
    t0 = agent.t
    assert run(agent, 2, until=lambda: _speed(agent) == 0.0)
    assert agent.t - t0 <= 0.5 + DT  # stale or not-fixed within the 0.5 s staleness bound
    assert any(e.kind == EventKind.alert and e.code == "fix_lost" for e in rec.events)
    assert agent.mission.state == MissionState.running  # the mission is kept
    agent.world.set_gnss("fixed")
    assert run(agent, 5, until=lambda: _speed(agent) > 0.5)


def test_obstacle_stops_and_emergency_stop_latches():
    agent, rec = make_agent()
    agent.on_mission(make_order())
    run(agent, 8)
    agent.world.faults.obstacle_m = 1.5
    assert run(agent, 0.2, until=lambda: _speed(agent) == 0.0)
    assert any(e.code == "obstacle" for e in rec.events)
    agent.world.faults.obstacle_m = None
    assert run(agent, 5, until=lambda: _speed(agent) > 0.5)
    agent.on_command(cmd(CommandName.estop))
    run(agent, 0.1)
    assert _speed(agent) == 0.0
    run(agent, 3)
    assert _speed(agent) == 0.0  # latched
    assert agent.on_command(cmd(CommandName.estop_reset)).accepted
    assert run(agent, 5, until=lambda: _speed(agent) > 0.5)


def test_link_loss_halts_after_the_timeout_and_resumes_only_on_command():
    agent, rec = make_agent()
    agent.on_mission(make_order())
    run(agent, 8)
    rec.silent_since = agent.t
    assert run(agent, 3.5, until=lambda: _speed(agent) == 0.0)
    assert 3.0 <= agent.t - rec.silent_since <= 3.0 + 2 * DT  # the link timeout, then within a period
    assert any(e.code == "link_lost" for e in rec.events)
    rec.silent_since = None
    run(agent, 5)
    assert _speed(agent) == 0.0  # still halted: someone must look first
    agent.on_command(cmd(CommandName.resume))
    assert run(agent, 5, until=lambda: _speed(agent) > 0.5)


def test_with_policy_continue_a_lost_link_does_not_stop_the_mower():
    agent, rec = make_agent(policy="continue")
    agent.on_mission(make_order())
    run(agent, 8)
    rec.silent_since = agent.t
    run(agent, 10)
    assert _speed(agent) > 0.5


def test_a_restarted_agent_resumes_its_mission_where_it_stopped(tmp_path):
    agent, _rec = make_agent(tmp_path)
    order = make_order(lines=4)
    agent.on_mission(order)
    run(agent, 60)
    seg = agent.mission.segment
    assert seg > 0
    agent._save()
    del agent  # killed

    again, _rec2 = make_agent(tmp_path)
    assert again.mission is not None and again.mission.order.mission_id == order.mission_id
    assert again.mission.segment == seg
    assert again.status().mission_state == MissionState.running
    assert run(again, 400, until=lambda: again.mission is None)
    assert again.finished.state == MissionState.completed


def test_boundary_recording_and_manual_drive_with_dead_man_timeout():
    agent, _ = make_agent()
    run(agent, 2)
    assert agent.on_command(cmd(CommandName.record_boundary_start)).accepted
    for _ in range(40):  # drive a circle by hand, repeating the command like a held button
        agent.on_command(cmd(CommandName.manual_drive, speed_mps=1.0, steering_deg=20.0, duration_s=0.5))
        run(agent, 0.5)
    agent.on_command(cmd(CommandName.manual_drive, speed_mps=1.0, steering_deg=20.0, duration_s=0.5))
    run(agent, 2.0)  # no repeat: the dead-man timeout stops it
    assert _speed(agent) == 0.0
    r = agent.on_command(cmd(CommandName.record_boundary_stop))
    assert r.accepted and len(r.data["points"]) > 50
    assert not agent.on_command(cmd(CommandName.record_boundary_stop)).accepted


def test_a_manual_drive_faster_than_the_configured_speed_is_refused_and_the_mower_stays():
    agent, _ = make_agent()
    run(agent, 2)
    too_fast = agent.on_command(cmd(CommandName.manual_drive, speed_mps=1.5, steering_deg=0.0))
    assert not too_fast.accepted and too_fast.reason == "this mower drives by hand at most 1 m/s"
    backing_too_fast = agent.on_command(cmd(CommandName.manual_drive, speed_mps=-1.2, steering_deg=0.0))
    assert not backing_too_fast.accepted
    run(agent, 1.0)
    assert _speed(agent) == 0.0
    # at the limit it drives, no faster than the limit
    for _ in range(4):
        assert agent.on_command(cmd(CommandName.manual_drive, speed_mps=1.0, steering_deg=0.0)).accepted
        run(agent, 0.25)
    assert 0.5 < _speed(agent) <= 1.0 + 1e-6
    # a mower configured slower refuses what the default allows
    agent.config = replace(agent.config, manual_speed_mps=0.4)
    slower = agent.on_command(cmd(CommandName.manual_drive, speed_mps=0.5, steering_deg=0.0))
    assert not slower.accepted and "at most 0.4 m/s" in slower.reason


def test_a_steering_bias_stops_the_mower_off_the_path_with_an_alert_until_resumed():
    agent, rec = make_agent()
    agent.on_mission(make_order(length=30.0))
    run(agent, 6)
    agent.world.inject(SimFault("steering_bias", 20.0))
    assert run(agent, 20, until=lambda: Reason.OFF_PATH in agent._decision.reasons)
    alert = next(e for e in rec.events if e.kind == EventKind.alert and e.code == "off_path")
    assert "off the plan" in alert.message
    run(agent, 3)
    assert agent.world.vehicle.v == pytest.approx(0.0, abs=0.01) and not agent.motors.status().blade_on
    assert agent.mission.state == MissionState.running  # halted, the mission kept
    # still off the plan: a resume does not move it
    assert agent.on_command(cmd(CommandName.resume)).accepted
    run(agent, 2)
    assert agent.world.vehicle.v == pytest.approx(0.0, abs=0.01)
    assert Reason.OFF_PATH in agent._decision.reasons


def test_the_radar_on_can_stops_the_mower_for_an_obstacle_and_when_it_goes_silent():
    channel = "agent-radar-test"
    with RadarEmulator(channel) as emu, RadarDriver(f"virtual:{channel}") as radar:
        rec = Recorder()
        agent = MowerAgent(
            AgentConfig(mower_id="m1", home=ORIGIN),
            motors=SimulatedDrives(),
            world=SimWorld(frame=LocalFrame(*ORIGIN), seed=1),
            radar=radar,
            publish_telemetry=rec.telemetry.append,
            publish_event=rec.events.append,
            link_age=rec.link_age,
        )
        rec.agent = agent
        agent.on_mission(make_order(length=30.0))
        assert run_wall(agent, 8.0, until=lambda: _speed(agent) > 1.0)
        assert rec.telemetry[-1].radar == "ars408"
        emu.set_objects(0, [(1.5, 0.3)])  # 1.5 m ahead of the front radar, in the corridor
        assert run_wall(agent, 3.0, until=lambda: Reason.OBSTACLE in agent._decision.reasons)
        assert any(e.kind == EventKind.alert and e.code == "obstacle" for e in rec.events)
        emu.set_objects(0, [])
        assert run_wall(agent, 5.0, until=lambda: _speed(agent) > 0.3)  # gone: drives on by itself
        emu.silence(1)  # the rear radar goes quiet: blind behind, so the mower stops
        assert run_wall(agent, 3.0, until=lambda: Reason.RADAR_STALE in agent._decision.reasons)
        run(agent, 0.1)
        assert _speed(agent) == 0.0


def test_a_real_mower_without_radar_halts_unless_it_is_left_out_explicitly():
    for setting, source, blind in (("required", "missing", True), ("none", "none", False)):
        rec = Recorder()
        agent = MowerAgent(
            AgentConfig(mower_id="m1", home=ORIGIN, radar=setting),
            motors=SimulatedDrives(),
            publish_telemetry=rec.telemetry.append,
        )
        rec.agent = agent
        run(agent, 1.0)
        assert agent.radar_source == source
        assert (Reason.RADAR_STALE in agent._decision.reasons) is blind


def run_wall(agent, seconds, until):
    """Tick in real time (the radar's frames come from a thread on the wall clock)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        agent.tick(DT)
        if until():
            return True
        time.sleep(DT)
    return False


def test_a_two_part_field_is_driven_to_the_end_through_the_marked_hop_between_its_parts():
    # two 8 x 6 m parts 6 m apart: every stage of a two-part mission (swaths, turns, the hop out of the
    # first part and into the second) in 150 m of driving
    field = MultiPolygon(
        [Polygon([(0, 0), (8, 0), (8, 6), (0, 6)]), Polygon([(14, 0), (22, 0), (22, 6), (14, 6)])]
    )
    doc = plan_field(field, PlanParams(cut_width_m=1.2, min_turn_radius_m=2.77)).to_feature_collection()
    hops = [f for f in doc["features"] if f["properties"].get("leaves_field")]
    assert len(hops) == 1 and hops[0]["properties"]["kind"] == "transit"
    order = MissionOrder(
        mission_id=1,
        origin=ORIGIN,
        field=mapping(field),
        plan=doc,
        cut_width_m=1.2,
        min_turn_radius_m=2.77,
        plan_hash=plan_hash(doc),
    )
    agent, rec = make_agent()
    assert agent.on_mission(order).accepted
    assert run(agent, 900, until=lambda: agent.mission is None)
    assert agent.finished.state == MissionState.completed
    assert not [e.code for e in rec.events if e.kind == EventKind.alert and e.code != "battery_only"]
    # the corridor is exactly the hop's: beside it, outside both parts, the mower would be stopped
    hop = LineString(hops[0]["geometry"]["coordinates"])
    beside = Point(11.0, -3.0)
    assert hop.distance(beside) > 2.0 and not field.buffer(0.5).contains(beside)
    (corridor,) = MissionRun(order, agent.config).corridors
    assert corridor.contains(hop.buffer(1.0)) and not corridor.contains(beside)
    sup = SafetySupervisor(
        field_polygon=field, body_outline=[(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]
    )
    sup.set_field(field, [corridor])
    assert not sup.update(0.0, healthy_at(0.0, hop.interpolate(0.5, normalized=True))).halted
    assert sup.update(0.1, healthy_at(0.1, beside)).halted


def healthy_at(now: float, p: Point) -> SafetyInputs:
    return SafetyInputs(
        fix_quality=4,
        last_fix_time=now,
        last_radar_time=now,
        last_link_time=now,
        last_loop_tick=now,
        position=(p.x, p.y),
        heading_rad=0.0,
    )


class NmeaBytes:
    """An NMEA byte stream as a serial port or TCP socket delivers it: what arrived since the last read."""

    def __init__(self, lon: float, lat: float):
        self.lon, self.lat, self.utc = lon, lat, 36000.0

    def read(self) -> bytes:
        time.sleep(0.2)  # a 5 Hz receiver: the read blocks until the next epoch
        self.utc += 0.2
        return nmea_emit.gga(self.utc, self.lat, self.lon, 4) + nmea_emit.hdt(90.0)


def test_the_real_vehicle_port_feeds_the_same_loop_nmea_in_radar_required():
    rec = Recorder()
    agent = MowerAgent(
        AgentConfig(mower_id="m1", home=ORIGIN),
        motors=SimulatedDrives(),
        vehicle=RealVehicle(NmeaBytes(8.5401, 47.3701)),
        publish_telemetry=rec.telemetry.append,
    )
    agent.motors.start()
    rec.agent = agent
    # the fix holds for a second, then only the missing radar keeps it halted
    assert run_wall(agent, 10.0, until=lambda: agent._decision.reasons == (Reason.RADAR_STALE,))
    run_wall(agent, 0.5, until=lambda: False)
    tel = rec.telemetry[-1]
    assert tel.fix_quality == 4 and tel.lon == pytest.approx(8.5401) and tel.lat == pytest.approx(47.3701)
    assert tel.radar == "missing"


def test_the_antenna_height_set_for_the_mower_reaches_its_tracking_stack():
    """``mower-agent run --antenna-height`` is the tilt compensation's lever arm: it must reach the stack
    that takes each fix back from the antenna's lean on a slope (0, the default, leaves fixes as they are)."""
    from onboard_agent.cli import build_parser

    args = build_parser().parse_args(["run", "--id", "m1", "--sim", "--antenna-height", "1.9"])
    assert args.antenna_height == 1.9
    order = make_order()
    tilted = MissionRun(order, AgentConfig(mower_id="m1", antenna_height_m=args.antenna_height))
    level = MissionRun(order, AgentConfig(mower_id="m1"))
    assert tilted.stack.antenna_height == 1.9 and level.stack.antenna_height == 0.0


def _order_with_a_tree_beside_the_outer_swath(mission_id: int) -> MissionOrder:
    """A thin tree 0.7 m beside the outermost swath: the deck (0.6 m from the cutter's path) passes it,
    the body (0.8 m) would hit it."""
    order = make_order(mission_id)
    feats = order.plan["features"]
    swaths = [LineString(f["geometry"]["coordinates"]) for f in feats if f["properties"]["cutting"]]
    lines = [s for s in swaths if s.length > 10.0]
    centroid = LineString([p for s in lines for p in s.coords]).centroid
    outer = max(lines, key=lambda s: s.distance(centroid))
    mid = outer.interpolate(0.5, normalized=True)
    (x0, y0), (x1, y1) = outer.coords[0], outer.coords[-1]
    nx, ny = -(y1 - y0) / outer.length, (x1 - x0) / outer.length
    if Point(mid.x + nx, mid.y + ny).distance(centroid) < mid.distance(centroid):
        nx, ny = -nx, -ny  # point away from the other swaths
    tree = Point(mid.x + 0.7 * nx, mid.y + 0.7 * ny).buffer(0.05)
    field = shape_of(order).difference(tree)
    return order.model_copy(update={"field": mapping(field)})


def shape_of(order: MissionOrder):
    from shapely.geometry import shape

    return shape(order.field)


def test_a_plan_checked_for_the_mowers_body_is_watched_with_the_whole_body():
    """The backend dispatches a plan only once the mower's body fits it, and says so in the order
    (``vehicle``): then the geofence keeps the whole body out of every zone, and a tree the deck would pass
    but the body would hit stops the mower before it touches it. A plan checked for no body keeps only
    the deck in the field, and only the deck is watched."""
    from onboard_agent.safety import place_body

    agent, _ = make_agent()
    checked = _order_with_a_tree_beside_the_outer_swath(1).model_copy(update={"vehicle": agent.profile})
    tree = Polygon(shape_of(checked).interiors[0])
    assert agent.on_mission(checked).accepted
    assert run(agent, 400, until=lambda: Reason.OUTSIDE_FIELD in agent._decision.reasons)
    run(agent, 3)  # braking to a standstill
    v = agent.world.vehicle
    assert v.v == pytest.approx(0.0, abs=0.01) and agent.mission.state == MissionState.running
    stopped_at = place_body(agent.profile.body(), (v.x, v.y, v.yaw))
    assert stopped_at.distance(tree) > 0.0  # stopped before the body touched it
    assert stopped_at.distance(tree) < 2.0  # and because of it, beside it

    agent, _ = make_agent()
    deck_only = _order_with_a_tree_beside_the_outer_swath(2)
    assert agent.on_mission(deck_only).accepted
    assert run(agent, 400, until=lambda: agent.mission is None)
    assert agent.finished.state == MissionState.completed


def way_back_order(agent, target, mission_id=7, start=None) -> MissionOrder:
    """A way back as the backend plans it (backend/planning/way_back.py), from where the mower stands."""
    from backend.planning.turns import Pose
    from backend.planning.vehicle import plan_params
    from backend.planning.way_back import plan_way_back

    frame = LocalFrame(*ORIGIN)
    lon, lat, yaw = agent.standing_pose()
    here = start or frame.to_local(lon, lat)
    field = Polygon([(-30, -30), (30, -30), (30, 30), (-30, 30)])
    way = plan_way_back(field, plan_params(agent.profile), Pose(*here, yaw), target)
    return MissionOrder(
        mission_id=mission_id,
        origin=ORIGIN,
        field=mapping(field),
        plan=way.plan,
        cut_width_m=agent.profile.cut_width_m,
        min_turn_radius_m=agent.profile.min_turn_radius_m,
        plan_hash=plan_hash(way.plan),
        vehicle=agent.profile,
        purpose="way_back",
    )


def test_a_way_back_is_driven_from_where_the_mower_stands_with_the_cutter_off():
    agent, rec = make_agent()
    assert run(agent, 10, until=lambda: agent.standing_pose() is not None)
    far = way_back_order(agent, (10.0, 10.0), start=(5.0, 0.0))  # planned from a place it is not at
    r = agent.on_mission(far)
    assert not r.accepted and "from where the way back starts; it has moved" in r.reason
    order = way_back_order(agent, (10.0, 10.0))
    assert agent.on_mission(order).accepted
    assert run(agent, 120, until=lambda: agent.mission is None)
    assert agent.finished.state == MissionState.completed
    done = [e for e in rec.events if e.kind == EventKind.state and e.code == "completed"][-1]
    assert done.message.startswith("arrived: standing")
    assert float(done.message.split()[2]) < 0.3
    driven = [t for t in rec.telemetry if t.mission_id == 7]
    assert driven and not any(t.cutting or t.blade_on for t in driven)
    x, y = LocalFrame(*ORIGIN).to_local(*agent.standing_pose()[:2])
    assert Point(x, y).distance(Point(10.0, 10.0)) < 0.3
