"""Video link benchmark: glass-to-glass latency, the backend's CPU per stream, and telemetry beside it.

    .venv/bin/python bench/bench_video.py [--seconds 20] [--warmup 5] [--rounds 3] [--size 640x480] [--fps 10]
                                          [--browser-policy idle|nice] [--browser-nice 10]

Runs the real backend (`mowfleet serve`, temp SQLite, the built UI from frontend/dist) and three simulated
mowers (`mower-agent run --sim`, real time) over Zenoh TCP on 127.0.0.1, and Debian's Chromium headless
with two pages of the real UI logged in. Phases of --seconds each, alternated --rounds times:

1. no stream: the camera panels closed; a WebSocket client of /api/v1/live records each telemetry
   sample's latency (arrival minus the sample's time on the mower's clock, the same machine's) and the
   backend's CPU time is read from /proc;
2. two streams: each page shows the camera panel of one mower (the real relay); the page records, for
   each frame drawn on its canvas, the capture time from the frame's header and the time drawImage
   returned. Glass-to-glass = drawn - captured. Telemetry latency and backend CPU are measured again.

The browser (Playwright's driver and Chromium, every thread) runs under SCHED_IDLE (--browser-policy idle,
the default) or at --browser-nice (--browser-policy nice): in a deployment it is on the operator's machine,
here it shares the cores with the backend and the mowers whose telemetry is measured. A niced process keeps
the CPU for its time slice when another thread wakes, so a niced browser still delays the backend's
telemetry by up to a slice per picture it decodes; under SCHED_IDLE it yields at once. The mowers' camera
processes run under SCHED_IDLE as they do on a mower (onboard_agent/video/worker.py).

Prints a table, then the same figures as one JSON object:
glass-to-glass p50/p99/max (ms) and frames drawn, the backend's CPU (percent of
one core, from its process time) with no stream and with two and the difference per stream, telemetry
latency p50/p99 (ms) in both phases and the change of p50 and p99 (over all rounds, and each round against
its own baseline with the median over the rounds; and apart for the two watched mowers and the one nobody
watches), and the load average (other processes share the cores: the figures move with it).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from playwright.sync_api import sync_playwright

from backend.launch import CHROMIUM, CHROMIUM_ARGS, DIST
from backend.launch_system import ADMIN_PASSWORD, System
from backend.live_client import SocketThread
from protocol.video import unpack_header

MOWERS = ("bench-tel", "bench-cam1", "bench-cam2")  # every one sends telemetry; the last two are watched


def pct(values: list[float], p: float) -> float:
    if not values:
        return float("nan")
    s = sorted(values)
    return s[min(len(s) - 1, round(p / 100 * (len(s) - 1)))]


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class TelemetryProbe(SocketThread):
    """/api/v1/live on its own thread: (arrival - sample time) of every telemetry sample, in seconds."""

    def __init__(self, url: str, token: str) -> None:
        self.latencies: list[tuple[float, float, str]] = []  # (arrival, latency, mower id)
        super().__init__(url, token, self._record)

    def _record(self, msg: str | bytes) -> None:
        now = time.time()
        data = json.loads(msg)
        if data.get("type") == "telemetry" and not data["telemetry"].get("replayed"):
            self.latencies.append((now, now - data["telemetry"]["t"], data["mower_id"]))

    def window(self, start: float, end: float, mowers: tuple[str, ...] = MOWERS) -> list[float]:
        return [lat for at, lat, m in list(self.latencies) if start <= at < end and m in mowers]


def measure(system: System, probe: TelemetryProbe, seconds: float) -> tuple[float, float, float]:
    """(start, end, the backend's CPU in % of a core) of a phase of `seconds`."""
    assert system.backend is not None
    start, cpu0 = time.time(), cpu_seconds(system.backend.pid)
    time.sleep(seconds)
    end, cpu1 = time.time(), cpu_seconds(system.backend.pid)
    return start, end, 100 * (cpu1 - cpu0) / (end - start)


def descendants(pid: int) -> list[int]:
    """The processes below this one (children, their children...), from /proc."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def deprioritise_browser(policy: str, nice: int) -> int:
    """Playwright's driver and the Chromium it runs (every thread of every process below the driver) under
    SCHED_IDLE (`policy` "idle") or at this nice value; returns how many threads. In a deployment the
    browser is on the operator's machine; here it shares the cores with the backend and the mowers it
    measures, and must not take their CPU. Threads and processes started later inherit it."""
    n = 0
    for pid in descendants(os.getpid()):
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if b"run-driver" not in cmdline:
            continue
        for proc in [pid, *descendants(pid)]:
            for task in Path(f"/proc/{proc}/task").glob("[0-9]*"):
                try:
                    if policy == "idle":
                        os.sched_setscheduler(int(task.name), os.SCHED_IDLE, os.sched_param(0))
                    else:
                        os.setpriority(os.PRIO_PROCESS, int(task.name), nice)
                    n += 1
                except OSError:
                    pass
    return n


def login_page(browser, base: str):
    page = browser.new_page(base_url=base, viewport={"width": 1280, "height": 900})
    page.goto("/")
    page.get_by_test_id("login-user").fill("admin")
    page.get_by_test_id("login-password").fill(ADMIN_PASSWORD)
    page.get_by_test_id("login-submit").click()
    page.get_by_test_id("role-badge").wait_for()
    return page


def open_camera(page, mower_id: str) -> None:
    page.evaluate("() => { window.mowfleetVideoDrawn = []; }")
    row = page.get_by_test_id("mower-list").locator(f"[data-mower-id={mower_id}]")
    row.click()  # selects it: the camera is the selected mower's
    row.get_by_test_id("mower-camera").click()
    page.wait_for_function("() => (window.mowfleetVideoDrawn || []).length > 0", timeout=120_000)


def close_camera(page) -> None:
    page.get_by_test_id("camera-close").click()


@dataclass
class Results:
    cpu_idle: float = 0.0  # the backend's CPU, % of a core, mean over the rounds
    cpu_streams: float = 0.0
    tel_idle: list[float] = field(default_factory=list)  # telemetry latencies (s), all rounds
    tel_streams: list[float] = field(default_factory=list)
    # the same, apart for the watched mowers and the one nobody watches
    watched: tuple[list[float], list[float]] = field(default_factory=lambda: ([], []))
    unwatched: tuple[list[float], list[float]] = field(default_factory=lambda: ([], []))
    g2g: list[float] = field(default_factory=list)  # glass-to-glass (ms)
    rounds: list[tuple[list[float], list[float]]] = field(default_factory=list)  # (no stream, two) each


class BrowserViewers:
    """The two streams shown in the camera panels of two pages of the real UI: glass-to-glass."""

    def __init__(self, pages: list) -> None:
        self.pages = pages

    def open(self) -> None:
        for page, m in zip(self.pages, MOWERS[1:], strict=True):
            open_camera(page, m)

    def close(self, since: float) -> list[float]:
        out: list[float] = []
        for page in self.pages:
            drawn = page.evaluate("() => window.mowfleetVideoDrawn")
            out += [1000 * (d["drawn"] - d["captured"]) for d in drawn if since <= d["drawn"]]
            close_camera(page)
        return out


class SocketViewers:
    """The two streams taken by WebSocket clients of /api/v1/mowers/{id}/video (no browser): capture to
    arrival at the client, and no browser's CPU beside what is measured."""

    def __init__(self, system: System) -> None:
        self.system = system
        self.clients: list[SocketThread] = []
        self.arrivals: list[tuple[float, float]] = []  # (arrival, capture time)

    def _frame(self, msg: str | bytes) -> None:
        if isinstance(msg, bytes):
            self.arrivals.append((time.time(), unpack_header(msg).captured_at))

    def open(self) -> None:
        base = self.system.base.replace("http", "ws")
        for m in MOWERS[1:]:
            url = f"{base}/api/v1/mowers/{m}/video"
            self.clients.append(SocketThread(url, self.system.token, self._frame))

    def close(self, since: float) -> list[float]:
        for c in self.clients:
            c.close()
        self.clients = []
        out = [1000 * (a - c) for a, c in self.arrivals if since <= a]
        self.arrivals = []
        return out


def run_rounds(
    system: System, probe: TelemetryProbe, viewers: BrowserViewers | SocketViewers, args: argparse.Namespace
) -> Results:
    res = Results()
    for _ in range(args.rounds):
        time.sleep(args.warmup)
        start0, end0, cpu = measure(system, probe, args.seconds)
        res.cpu_idle += cpu / args.rounds
        viewers.open()
        time.sleep(args.warmup)
        start1, end1, cpu = measure(system, probe, args.seconds)
        res.cpu_streams += cpu / args.rounds
        idle, streams = probe.window(start0, end0), probe.window(start1, end1)
        res.tel_idle += idle
        res.tel_streams += streams
        for i, (s, e) in enumerate(((start0, end0), (start1, end1))):
            res.watched[i].extend(probe.window(s, e, MOWERS[1:]))
            res.unwatched[i].extend(probe.window(s, e, MOWERS[:1]))
        res.rounds.append((idle, streams))
        res.g2g += viewers.close(start1)
    return res


def run(args: argparse.Namespace) -> Results:
    with tempfile.TemporaryDirectory(prefix="bench-video-") as tmp:
        system = System(Path(tmp), time_scale=1.0)
        try:
            system.start_backend({"MOWFLEET_STATIC_DIR": str(DIST)})
            for m in MOWERS:
                system.register(m)
                system.start_agent(m, "--camera-size", args.size, "--camera-fps", f"{args.fps:g}")
            for m in MOWERS:
                system.wait_online(m, 120)
            probe = TelemetryProbe(system.base.replace("http", "ws") + "/api/v1/live", system.token)
            if args.viewers == "sockets":
                res = run_rounds(system, probe, SocketViewers(system), args)
            else:
                with sync_playwright() as pw:
                    browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
                    # the same pages in both phases (logged in, the map and fleet drawn): only the cameras
                    # differ
                    deprioritise_browser(args.browser_policy, args.browser_nice)
                    pages = [login_page(browser, system.base) for _ in MOWERS[1:]]
                    deprioritise_browser(args.browser_policy, args.browser_nice)  # the pages' renderers too
                    res = run_rounds(system, probe, BrowserViewers(pages), args)
                    browser.close()
            probe.close()
        finally:
            system.stop()
    return res


def change_pct(before: list[float], after: list[float], p: float) -> float | None:
    if not before or not after:
        return None
    return round(100 * (pct(after, p) / pct(before, p) - 1), 1)


def summary(res: Results, args: argparse.Namespace) -> dict:
    t0 = [1000 * v for v in res.tel_idle]
    t2 = [1000 * v for v in res.tel_streams]
    paired = [(change_pct(a, b, 50), change_pct(a, b, 99)) for a, b in res.rounds]
    g2g = res.g2g
    return {
        "size": args.size,
        "fps": args.fps,
        "seconds": args.seconds,
        "rounds": args.rounds,
        "glass_to_glass_ms": {
            "p50": round(pct(g2g, 50), 1),
            "p99": round(pct(g2g, 99), 1),
            "max": round(max(g2g, default=float("nan")), 1),
            "frames_drawn": len(g2g),
            "fps_per_stream": round(len(g2g) / 2 / args.seconds / args.rounds, 2),
        },
        "backend_cpu_pct_of_one_core": {
            "no_stream": round(res.cpu_idle, 1),
            "two_streams": round(res.cpu_streams, 1),
            "per_stream": round((res.cpu_streams - res.cpu_idle) / 2, 1),
        },
        "telemetry_latency_ms": {
            "no_stream": {"p50": round(pct(t0, 50), 1), "p99": round(pct(t0, 99), 1), "samples": len(t0)},
            "two_streams": {"p50": round(pct(t2, 50), 1), "p99": round(pct(t2, 99), 1), "samples": len(t2)},
            "p50_change_pct": change_pct(t0, t2, 50),
            "p99_change_pct": change_pct(t0, t2, 99),
            # each round's two-stream phase against its own no-stream phase just before it, then the median
            # over the rounds: the load of other processes drifts between rounds more than within one
            "per_round_change_pct": [{"p50": a, "p99": b} for a, b in paired],
            "median_round_p50_change_pct": _median([a for a, _ in paired]),
            "median_round_p99_change_pct": _median([b for _, b in paired]),
            "watched_mowers_change_pct": _changes(res.watched),
            "unwatched_mower_change_pct": _changes(res.unwatched),
        },
        "mean_telemetry_latency_ms": {
            "no_stream": round(statistics.fmean(t0), 1) if t0 else None,
            "two_streams": round(statistics.fmean(t2), 1) if t2 else None,
        },
        "viewers": args.viewers,
        "browser": "SCHED_IDLE" if args.browser_policy == "idle" else f"nice {args.browser_nice}",
        "loadavg": os.getloadavg(),
    }


def _changes(phases: tuple[list[float], list[float]]) -> dict[str, float | None]:
    before, after = phases
    return {"p50": change_pct(before, after, 50), "p99": change_pct(before, after, 99)}


def _median(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return round(statistics.median(known), 1) if known else None


def print_table(out: dict, res: Results) -> None:
    g, c, t = out["glass_to_glass_ms"], out["backend_cpu_pct_of_one_core"], out["telemetry_latency_ms"]
    w, u = t["watched_mowers_change_pct"], t["unwatched_mower_change_pct"]
    t0p, t2p = t["no_stream"], t["two_streams"]
    latency = (
        "glass-to-glass latency p50 / p99 (ms)"
        if out["viewers"] == "browser"
        else "capture to WebSocket client latency p50 / p99 (ms)"
    )
    rows = [
        (latency, f"{g['p50']} / {g['p99']}  (target p99 <= 300)"),
        ("frames drawn (per stream fps)", f"{g['frames_drawn']} ({g['fps_per_stream']})"),
        ("backend CPU, no stream / two streams (% of a core)", f"{c['no_stream']} / {c['two_streams']}"),
        ("backend CPU per stream (% of a core)", f"{c['per_stream']}"),
        ("telemetry latency p50 / p99, no stream (ms)", f"{t0p['p50']} / {t0p['p99']}"),
        ("telemetry latency p50 / p99, two streams (ms)", f"{t2p['p50']} / {t2p['p99']}"),
        ("telemetry latency change p50 / p99 (%)", f"{t['p50_change_pct']} / {t['p99_change_pct']}  (<= 10)"),
        (
            "telemetry latency change, median of rounds p50 / p99 (%)",
            f"{t['median_round_p50_change_pct']} / {t['median_round_p99_change_pct']}  (<= 10)",
        ),
        (
            "  of the two watched mowers | of the other p50 / p99 (%)",
            f"{w['p50']} / {w['p99']} | {u['p50']} / {u['p99']}",
        ),
    ]
    for i, (idle, streams) in enumerate(res.rounds, 1):
        a, b = [1000 * v for v in idle], [1000 * v for v in streams]
        rows.append(
            (
                f"  round {i}: telemetry p50 / p99, no stream | two streams (ms)",
                f"{pct(a, 50):.1f} / {pct(a, 99):.1f} | {pct(b, 50):.1f} / {pct(b, 99):.1f}",
            )
        )
    rows.append(("load average", " ".join(f"{v:.2f}" for v in out["loadavg"])))
    rows.append(("the browser runs at", out["browser"]))
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--warmup", type=float, default=5.0)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--fps", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=3, help="no-stream / two-stream phases, alternated")
    ap.add_argument(
        "--viewers",
        choices=["browser", "sockets"],
        default="browser",
        help="who watches the two streams: the UI in headless Chromium (glass-to-glass), or WebSocket "
        "clients (capture to arrival, no browser beside the system)",
    )
    ap.add_argument(
        "--browser-policy",
        choices=["idle", "nice"],
        default="idle",
        help="the browser under SCHED_IDLE (it yields the CPU to the system at once), or at --browser-nice",
    )
    ap.add_argument(
        "--browser-nice", type=int, default=10, help="the browser's nice value with --browser-policy nice"
    )
    args = ap.parse_args()
    if not (DIST / "index.html").exists():
        print("the UI is not built: run `make frontend`", file=sys.stderr)
        return 2
    res = run(args)
    out = summary(res, args)
    print_table(out, res)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
