import json
import subprocess
import sys

import pytest
from shapely.geometry import LineString, Point, Polygon, mapping

from onboard_agent.cli import main
from onboard_agent.sim.reference_plans import paper_experiment_plan, to_wgs84

KEYS = {
    "cross_track_rms_m",
    "cross_track_p95_m",
    "cross_track_max_m",
    "missed_fraction",
    "duration_s",
    "wall_time_s",
    "real_time_factor",
    "cross_track_rms_forward_m",
    "cross_track_rms_reverse_m",
}


def test_simulate_end_to_end_writes_stats_and_a_track(tmp_path, capsys):
    plan = tmp_path / "plan.geojson"
    plan.write_text(json.dumps(paper_experiment_plan(length=10.0, n_lines=2)))
    out = tmp_path / "track.geojson"
    code = main(["simulate", str(plan), "--local", "--controller", "lqr", "--seed", "3", "--out", str(out)])
    assert code == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats.keys() >= KEYS and stats["completed"]
    assert 0.0 <= stats["missed_fraction"] < 0.2
    track = json.loads(out.read_text())
    assert track["type"] == "FeatureCollection" and track["features"]
    props = track["features"][0]["properties"]
    assert {"seq", "kind", "direction", "cutting"} <= props.keys()
    n_points = sum(len(f["geometry"]["coordinates"]) for f in track["features"])
    assert n_points >= 10 * stats["duration_s"] * 0.9  # sampled at 10 Hz or more


def test_simulate_wgs84_plan_through_the_console_script(tmp_path):
    plan = tmp_path / "plan.geojson"
    plan.write_text(json.dumps(to_wgs84(paper_experiment_plan(length=8.0, n_lines=2), 8.54, 47.37)))
    out = tmp_path / "track.geojson"
    proc = subprocess.run(
        [sys.executable, "-m", "onboard_agent.cli", "simulate", str(plan), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    stats = json.loads(proc.stdout)
    assert stats["cross_track_rms_m"] < 0.5
    lon, lat = json.loads(out.read_text())["features"][-1]["geometry"]["coordinates"][-1]
    assert abs(lon - 8.54) < 0.01 and abs(lat - 47.37) < 0.01


def test_bad_input_exits_2_with_one_clear_line(tmp_path, capsys):
    bad = tmp_path / "bad.geojson"
    bad.write_text('{"type": "FeatureCollection", "features": []}')
    assert main(["simulate", str(bad), "--local"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no features" in err and len(err.splitlines()) == 1
    assert main(["simulate", str(tmp_path / "missing.geojson")]) == 2


def test_run_refuses_bad_arguments_clearly(capsys):
    assert main(["run", "--id", "m1/../x", "--sim"]) == 2
    assert "--id" in capsys.readouterr().err
    assert main(["run", "--id", "m1", "--sim", "--zenoh", "udp/1.2.3.4:7447"]) == 2
    assert "tcp/HOST:PORT" in capsys.readouterr().err
    # several routers: every one must be a TCP or TLS endpoint, and TLS anywhere needs the CA
    assert main(["run", "--id", "m1", "--sim", "--zenoh", "tcp/127.0.0.1:7447,udp/1.2.3.4:7447"]) == 2
    assert "tcp/HOST:PORT" in capsys.readouterr().err
    assert main(["run", "--id", "m1", "--sim", "--zenoh", "tcp/127.0.0.1:7447,tls/zenoh-2:7447"]) == 2
    assert "MOWER_ZENOH_TLS_ROOT_CA" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("profile", "words"),
    [
        (
            "[vehicle]\nwheelbase_m = 1.6\nmax_steer_deg = 30\nmin_turn_radius_m = 2.0\n",
            "tighter than the steering",
        ),
        (
            "[vehicle]\nfootprint = {coordinates = [[[0.5, -1], [2, -1], [2, 1], [0.5, -1]]]}\n",
            "wheel",
        ),
        ("[vehicle]\ndeck_height_cm = [30, 8]\n", "deck_height_cm"),
        ("[vehicle\n", "not valid TOML"),
        ("name = 'no table'\n", "'vehicle' table"),
    ],
)
def test_run_refuses_an_inconsistent_profile_with_one_line(tmp_path, capsys, profile, words):
    config = tmp_path / "mower.toml"
    config.write_text(profile)
    assert main(["run", "--id", "m1", "--sim", "--config", str(config)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(config) in err and words in err, err


def _plan_and_field(tmp_path, hole=None):
    doc = paper_experiment_plan(length=20.0, n_lines=3)
    doc.pop("start", None)
    path = LineString([p for f in doc["features"] for p in f["geometry"]["coordinates"]])
    field = path.buffer(4.0)
    if hole is not None:
        field = Polygon(field.exterior, [hole])
    doc.pop("field", None)
    plan, field_file = tmp_path / "plan.geojson", tmp_path / "field.geojson"
    plan.write_text(json.dumps(doc))
    field_file.write_text(json.dumps(mapping(field)))
    return str(plan), str(field_file)


def test_simulate_reports_why_a_fault_halted_it(tmp_path, capsys):
    plan, field = _plan_and_field(tmp_path)
    assert main(["simulate", plan, "--local", "--field", field]) == 0
    clean = json.loads(capsys.readouterr().out)
    assert clean["completed"] and clean["halted_reason"] is None
    assert main(["simulate", plan, "--local", "--field", field, "--fault", "steering_bias:20@5"]) == 0
    biased = json.loads(capsys.readouterr().out)
    assert not biased["completed"] and biased["halted_reason"] == "off_path"
    for bad in ("steering_bias", "wobble:3@1", "slip:2", "steering_bias:3@-1", "slip:0.1@soon"):
        assert main(["simulate", plan, "--local", "--fault", bad]) == 2
        err = capsys.readouterr().err.strip()
        assert "--fault" in err and len(err.splitlines()) == 1


def test_simulate_refuses_a_plan_that_crosses_a_zone_or_leaves_the_field(tmp_path, capsys):
    tree = list(Point(0.0, 10.0).buffer(0.15).exterior.coords)  # on the first line
    plan, field = _plan_and_field(tmp_path, hole=tree)
    assert main(["simulate", plan, "--local", "--field", field]) == 2
    err = capsys.readouterr().err.strip()
    assert "enters the exclusion zone at 0.0, 10.0" in err and len(err.splitlines()) == 1
    small = tmp_path / "small.geojson"
    small.write_text(json.dumps(mapping(Polygon([(-2, -2), (10, -2), (10, 15), (-2, 15)]))))
    assert main(["simulate", plan, "--local", "--field", str(small)]) == 2
    assert "leaves the field by" in capsys.readouterr().err


def test_run_refuses_a_radar_channel_it_cannot_read(capsys):
    assert main(["run", "--id", "m1", "--radar", "virtual:"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mower-agent: --radar:") and len(err.splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (
            ["--can", "socketcand:can0"],
            "--can: a socketcand channel must look like socketcand:CHANNEL@HOST:PORT",
        ),
        (["--can", "socketcand:can0@127.0.0.1:99999"], "--can: a socketcand channel"),
        (["--handshake-timeout-ms", "0"], "--handshake-timeout-ms 0: expected 10 to 60000 ms"),
        (["--drive-heartbeat-ms", "70000"], "--drive-heartbeat-ms 70000: expected 10 to 60000 ms"),
        (["--fix-stale-ms", "5"], "--fix-stale-ms 5: expected 10 to 10000 ms"),
        (["--radar-timeout-ms", "20000"], "--radar-timeout-ms 20000: expected 10 to 10000 ms"),
    ],
)
def test_run_refuses_drive_settings_it_cannot_use(capsys, args, words):
    assert main(["run", "--id", "m1", "--gps", "tcp://127.0.0.1:1", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1, err


def test_run_defaults_to_the_mowers_own_can_bus():
    from onboard_agent.cli import build_parser

    args = build_parser().parse_args(["run", "--id", "m1"])
    assert args.can == "socketcan:can0" and args.handshake_timeout_ms is None


def test_the_rig_refuses_bad_arguments_clearly(capsys):
    assert main(["rig", "--home", "north"]) == 2
    assert main(["rig", "--hub-port", "70000"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [
        "mower-agent: --home 'north': expected LON,LAT",
        "mower-agent: --hub-port 70000: not a TCP port",
    ]
