"""Live map benchmark: the frame rate of the browser's map while 50 mowers send telemetry at 5 Hz.

    .venv/bin/python bench/bench_ui_fleet_fps.py [--mowers 50] [--hz 5] [--seconds 20] [--prefill 600]
        [--warmup 5] [--ui frontend/dist]

Runs the real backend (`mowfleet serve`, temp SQLite, the built UI from frontend/dist) with one simulated
mower (a real agent process) on a real mission, and a second process publishing the telemetry of the other
mowers over Zenoh TCP like agents do (a liveliness token and a publisher each; every mower drives circles
in its own cell of a grid). The telemetry reaches the page the real way: Zenoh -> backend ingest -> live
hub -> WebSocket. The first --prefill seconds of driving are sent ten times faster than real time, so that
the trails are as long as after ten minutes of watching (the UI keeps 3000 points a mower); the window
starts once the page receives telemetry at the real-time rate again, after --warmup.

Debian's Chromium headless logs in and shows the whole fleet at zoom 18 (markers rotated to the heading,
trails, the mission's mowed area), and requestAnimationFrame timestamps are recorded over --seconds.
Prints one JSON object: the rAF rate of a blank page in the same browser (the baseline: headless Chromium
paces frames at 60 Hz, and --disable-frame-rate-limit / --disable-gpu-vsync do not lift that), mean fps,
p5 fps (1000 / the 95th percentile frame interval), the longest frame, telemetry messages received in the
window, the page's main-thread time per telemetry message (its WebSocket handler alone, and all of the
page's main-thread work in the window from Chromium's Performance metrics, divided by the messages) and
the machine's load average, since other processes share its cores.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import secrets
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import httpx
from playwright.sync_api import sync_playwright

from backend.launch import CHROMIUM, CHROMIUM_ARGS, DIST, any_free_port, serve_backend, ui_settings
from protocol.geo import LocalFrame

ROOT = Path(__file__).resolve().parent.parent

PASSWORD = secrets.token_urlsafe(18)  # per run: `mowfleet serve` refuses committed passwords
HOME_LON, HOME_LAT = 8.5400, 47.3700  # the simulated mower's parking place, south-west of the field
HOME_FRAME = LocalFrame(HOME_LON, HOME_LAT)
CELL_M = 30.0  # each published mower circles in its own cell of a grid north-east of the field
RADIUS_M = 10.0
SPEED_MPS = 1.5
SCREENSHOT = ROOT / "test-artifacts" / "bench" / "bench_ui_fleet_fps.png"
FAST_FORWARD = 10.0  # how much faster than real time the prefill is sent

# Counts WebSocket messages and times the page's own message handler (set as ws.onmessage).
PAGE_PROBE = """
(() => {
  const probe = { messages: 0, telemetry: 0, handlerMs: 0 };
  window.__live = probe;
  const desc = Object.getOwnPropertyDescriptor(WebSocket.prototype, "onmessage");
  Object.defineProperty(WebSocket.prototype, "onmessage", {
    get() { return desc.get.call(this); },
    set(fn) {
      desc.set.call(this, typeof fn !== "function" ? fn : function (ev) {
        const t0 = performance.now();
        try { return fn.call(this, ev); } finally {
          probe.handlerMs += performance.now() - t0;
          probe.messages += 1;
          // a frame is one message or, batched, a JSON array of them
          if (typeof ev.data === "string") probe.telemetry += ev.data.split('{"type":"telemetry"').length - 1;
        }
      });
    },
  });
})();
"""

# requestAnimationFrame timestamps for a while, with the probe's counters at the start and the end.
FRAMES = """
(ms) => new Promise((resolve) => {
  const live = () => ({ ...(window.__live || { messages: 0, telemetry: 0, handlerMs: 0 }) });
  const stamps = [];
  const start = live();
  const tick = (t) => {
    stamps.push(t);
    if (t - stamps[0] < ms) requestAnimationFrame(tick);
    else resolve({ stamps, start, end: live() });
  };
  requestAnimationFrame(tick);
})
"""


def lonlat(x: float, y: float) -> tuple[float, float]:
    """Metres east/north of the simulated mower's home to lon/lat."""
    return HOME_FRAME.to_wgs84(x, y)


def publish(endpoint: str, ids: list[str], hz: float, prefill_s: float) -> None:
    """Telemetry of many mowers from one process, each with its liveliness token: first prefill_s of driving
    sent FAST_FORWARD times faster than real time (so that trails are as long as after a while of
    watching), then hz per mower in real time until the process is stopped."""
    import zenoh

    from protocol import keys
    from protocol.zenoh_config import session_config

    session = zenoh.open(session_config("client", connect=[endpoint]))
    _alive = [session.liveliness().declare_token(keys.alive(mid)) for mid in ids]  # held while publishing
    pubs = [
        session.declare_publisher(keys.telemetry(mid), congestion_control=zenoh.CongestionControl.BLOCK)
        for mid in ids
    ]
    side = math.ceil(math.sqrt(len(ids)))
    boot = uuid.uuid4().hex[:12]
    omega = SPEED_MPS / RADIUS_M
    period = 1.0 / hz
    fast = int(prefill_s * hz)
    wall0 = time.time()
    t0 = wall0 - prefill_s  # the agents' clock: prefill_s in the past, catching up during the fast-forward
    for k in itertools.count():
        sim = k * period
        wall = wall0 + (sim / FAST_FORWARD if k < fast else prefill_s / FAST_FORWARD + sim - prefill_s)
        delay = wall - time.time()
        if delay > 0:
            time.sleep(delay)
        now = t0 + sim if k < fast else time.time()
        for i, pub in enumerate(pubs):
            cx, cy = 60.0 + CELL_M * (i % side), 20.0 + CELL_M * (i // side)
            a = omega * sim + i  # counter-clockwise around (cx, cy)
            lon, lat = lonlat(cx + RADIUS_M * math.cos(a), cy + RADIUS_M * math.sin(a))
            heading = (-math.degrees(a)) % 360.0  # tangent of a counter-clockwise circle, compass degrees
            msg = {
                "v": 1,
                "mower_id": ids[i],
                "boot": boot,
                "seq": k,
                "t": now,
                "lon": lon,
                "lat": lat,
                "heading_deg": round(heading, 2),
                "speed_mps": SPEED_MPS,
                "fix_quality": 4 if (k + i) % 40 else 5,
                "blade_on": True,
                "power": {"battery_pct": 90.0 - 0.001 * k - i % 7},
            }
            pub.put(json.dumps(msg, separators=(",", ":")))
        if k == fast:
            print(f"publisher: prefill sent, {time.time() - wall:.2f} s behind", file=sys.stderr, flush=True)


def catch_up(page, rate: float, timeout_s: float = 90.0) -> float | None:
    """Waits until the page receives telemetry at about the real-time rate (the prefill's backlog gone);
    returns how long that took, or None if it did not within timeout_s."""
    count = "() => window.__live.telemetry"
    t0 = time.monotonic()
    last = page.evaluate(count)
    while time.monotonic() - t0 < timeout_s:
        time.sleep(2.0)
        n = page.evaluate(count)
        if n - last <= 2.0 * rate * 1.2:
            return round(time.monotonic() - t0, 1)
        last = n
    return None


def frame_figures(stamps: list[float]) -> dict:
    intervals = sorted(b - a for a, b in itertools.pairwise(stamps))
    p95 = intervals[min(len(intervals) - 1, int(0.95 * len(intervals)))]
    span = stamps[-1] - stamps[0]
    return {
        "frames": len(intervals),
        "fps_mean": round(1000.0 * len(intervals) / span, 1),
        "fps_p5": round(1000.0 / p95, 1),
        "frame_ms_median": round(statistics.median(intervals), 2),
        "frame_ms_p95": round(p95, 2),
        "frame_ms_longest": round(intervals[-1], 1),
        "frames_over_50ms": sum(i > 50.0 for i in intervals),
    }


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mowers", type=int, default=50, help="mowers in all, the simulated one included")
    ap.add_argument("--hz", type=float, default=5.0)
    ap.add_argument("--seconds", type=float, default=20.0, help="measurement window")
    ap.add_argument(
        "--prefill",
        type=float,
        default=600.0,
        help=f"seconds of driving sent {FAST_FORWARD:g}x faster first (600: trails at the UI's 3000 points)",
    )
    ap.add_argument("--warmup", type=float, default=5.0, help="real-time telemetry before the window")
    ap.add_argument("--ui", type=Path, default=DIST, help="the built UI to serve (to compare builds)")
    ap.add_argument("--publish", nargs=2, metavar=("ENDPOINT", "PREFILL"), help=argparse.SUPPRESS)
    return ap.parse_args()


def main() -> int:
    args = parse_args()
    ids = [f"load-{i:02d}" for i in range(1, args.mowers)]
    if args.publish:
        publish(args.publish[0], ids, args.hz, float(args.publish[1]))
        return 0
    if not (args.ui / "index.html").exists():
        raise SystemExit(f"no built UI in {args.ui}: run `make frontend`")
    SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)

    zenoh_endpoint = f"tcp/127.0.0.1:{any_free_port()}"
    extra = {
        "MOWFLEET_ZENOH_LISTEN": zenoh_endpoint,
        "MOWFLEET_SIM_MOWERS": "1",
        "MOWFLEET_SIM_TIME_SCALE": "1",
        "MOWFLEET_SIM_HOME": f"[{HOME_LON}, {HOME_LAT}]",
        "MOWFLEET_STATIC_DIR": str(args.ui.resolve()),
    }
    with (
        tempfile.TemporaryDirectory() as data,
        serve_backend(Path(data), ui_settings(Path(data), PASSWORD) | extra) as backend,
        sync_playwright() as pw,
    ):
        base = backend.base
        api, plan_id = seed_fleet(base, ids)
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        blank = browser.new_page(viewport={"width": 1400, "height": 900})
        baseline = frame_figures(blank.evaluate(FRAMES, 5000)["stamps"])
        blank.close()
        page = open_fleet_map(browser, base)

        publisher_args = ["--mowers", str(args.mowers), "--hz", str(args.hz)]
        publisher_args += ["--publish", zenoh_endpoint, str(args.prefill)]
        publisher = subprocess.Popen([sys.executable, __file__, *publisher_args])
        prefilled = time.monotonic() + args.prefill / FAST_FORWARD
        try:
            measured = measure_map(page, api, args, plan_id, prefilled)
            browser.close()
        finally:
            publisher.terminate()
            publisher.wait(10)
    print(json.dumps(result(args, baseline, measured), indent=2))
    return 0


def seed_fleet(base: str, ids: list[str]) -> tuple[httpx.Client, str]:
    """Registers the published mowers, a field and its plan, and waits for the simulated mower to come
    online; returns the API client (logged in as admin) and the plan's id."""
    token = httpx.post(f"{base}/api/v1/auth/token", data={"username": "admin", "password": PASSWORD}).json()[
        "access_token"
    ]
    api = httpx.Client(base_url=f"{base}/api/v1", headers={"Authorization": f"Bearer {token}"}, timeout=30)
    for k, mid in enumerate(ids, start=1):
        api.post("/mowers", json={"id": mid, "name": f"Mower {k:02d}", "approved": True}).raise_for_status()
    ring = [list(lonlat(x, y)) for x, y in [(-5, -5), (45, -5), (45, 35), (-5, 35), (-5, -5)]]
    field = {"name": "Bench lawn", "geometry": {"type": "Polygon", "coordinates": [ring]}}
    field_id = api.post("/fields", json=field).raise_for_status().json()["id"]
    deadline = time.monotonic() + 30
    while not api.get("/mowers/sim-1").json().get("online"):
        if time.monotonic() > deadline:
            raise SystemExit("the simulated mower did not come online")
        time.sleep(0.2)
    # planned for the simulated mower's own profile, which it announced on coming online
    params = {"mower_id": "sim-1", "pattern": "round_trip", "headland_passes": 0}
    plan_id = api.post(f"/fields/{field_id}/plans", json=params).raise_for_status().json()["id"]
    return api, plan_id


def open_fleet_map(browser, base: str):
    """A page logged in on the fleet tab, the map centred on the middle of the fleet."""
    page = browser.new_page(viewport={"width": 1400, "height": 900}, base_url=base)
    page.add_init_script(PAGE_PROBE)
    page.goto("/")
    page.get_by_test_id("login-user").fill("admin")
    page.get_by_test_id("login-password").fill(PASSWORD)
    page.get_by_test_id("login-submit").click()
    page.get_by_test_id("tab-fleet").click()
    lon, lat = lonlat(130.0, 110.0)  # the middle of the fleet, all of it in view at zoom 18
    page.get_by_test_id("goto-input").fill(f"{lat:.7f}, {lon:.7f}")
    page.get_by_test_id("goto-submit").click()
    return page


def measure_map(page, api: httpx.Client, args: argparse.Namespace, plan_id: str, prefilled: float) -> dict:
    """Once the page shows every mower and the simulated one runs its mission, and the prefill is drained:
    the frames and the main thread's metrics over the window, and what the page and the fleet show."""
    rows = page.get_by_test_id("mower-list").locator("li.mower")
    deadline = time.monotonic() + 30
    while rows.count() < args.mowers or page.locator(".mf-mower").count() < args.mowers:
        if time.monotonic() > deadline:
            raise SystemExit(f"the page shows {rows.count()} mowers, not {args.mowers}")
        page.wait_for_timeout(200)

    mission = api.post("/missions", json={"plan_id": plan_id, "mower_id": "sim-1"}).raise_for_status()
    api.post(f"/missions/{mission.json()['id']}/dispatch").raise_for_status()
    page.get_by_test_id("mission-state").filter(has_text="running").wait_for(timeout=30_000)
    time.sleep(max(0.0, prefilled - time.monotonic()))
    caught_up = catch_up(page, args.mowers * args.hz)
    time.sleep(args.warmup)

    cdp = page.context.new_cdp_session(page)
    cdp.send("Performance.enable")
    before = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
    load = (round(os.getloadavg()[0], 2),)
    run = page.evaluate(FRAMES, args.seconds * 1000)
    after = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
    mowed = page.locator("path[fill='#22c55e']").count()
    page.screenshot(path=str(SCREENSHOT))
    online = sum(m["online"] for m in api.get("/mowers").json())
    return {
        "caught_up": caught_up,
        "before": before,
        "after": after,
        "load": load,
        "run": run,
        "mowed": mowed,
        "online": online,
    }


def result(args: argparse.Namespace, baseline: dict, measured: dict) -> dict:
    """The figures printed: the feed, the frame rates of a blank page and the fleet map, and the main
    thread's time per telemetry message."""
    run, before, after = measured["run"], measured["before"], measured["after"]
    telemetry = run["end"]["telemetry"] - run["start"]["telemetry"]
    span_s = (run["stamps"][-1] - run["stamps"][0]) / 1000.0
    per_msg = {
        key: round(1000.0 * (after[key] - before[key]) / max(telemetry, 1), 3)
        for key in ("TaskDuration", "ScriptDuration", "LayoutDuration", "RecalcStyleDuration")
    }
    return {
        "feed": (
            f"{args.mowers - 1} mowers published over Zenoh by one process + 1 simulated mower "
            "(agent process) on a mission; Zenoh -> backend -> live hub -> WebSocket -> page; "
            f"trails prefilled with {args.prefill:g} s of driving sent {FAST_FORWARD:g}x faster"
        ),
        "mowers_online": measured["online"],
        "telemetry_hz_per_mower": args.hz,
        "prefill_backlog_drained_after_s": measured["caught_up"],
        "window_s": round(span_s, 1),
        "telemetry_messages": telemetry,
        "telemetry_per_s": round(telemetry / span_s, 1),
        "chromium_args": CHROMIUM_ARGS,
        "load_average_1min": {"before": measured["load"][0], "after": round(os.getloadavg()[0], 2)},
        "cpus": os.cpu_count(),
        "baseline_blank_page": baseline,
        "fleet_map": frame_figures(run["stamps"]),
        "main_thread_ms_per_telemetry": {
            "ws_handler": round((run["end"]["handlerMs"] - run["start"]["handlerMs"]) / max(telemetry, 1), 3),
            "all_tasks": per_msg["TaskDuration"],
            "script": per_msg["ScriptDuration"],
            "layout": per_msg["LayoutDuration"],
            "style": per_msg["RecalcStyleDuration"],
        },
        "main_thread_busy_share": round((after["TaskDuration"] - before["TaskDuration"]) / span_s, 3),
        "mowed_area_paths": measured["mowed"],
        "telemetry_messages_since_login": run["end"]["telemetry"],
        "screenshot": str(SCREENSHOT.relative_to(ROOT)),
    }


if __name__ == "__main__":
    sys.exit(main())
