"""Plan preview benchmark: how long the browser takes to draw the plan of a 100 ha field.

    .venv/bin/python bench/bench_ui_plan_render.py [--side 1000] [--cut-width 2.4] [--sample 5] [--runs 3]

Runs the real backend (`mowfleet serve`, temp SQLite, the built UI from frontend/dist) and Debian's Chromium
headless. A square field of side x side metres is created; the planner's answer for it is a synthetic
boustrophedon plan in the plan format (swaths sampled every --sample metres, 0.25 m turns, three headland
passes: about 1e5 points for 100 ha), so the figure is the UI's alone. Prints one JSON object:
points and features of the plan, response bytes, the layer build time the UI reports, the time from the
click on "Plan coverage" to the first painted frame after the answer, and the time to show an existing plan
again (no network), best and median of the runs.
"""

from __future__ import annotations

import argparse
import gzip
import itertools
import json
import math
import re
import secrets
import statistics
import sys
import tempfile
from pathlib import Path

import httpx
from playwright.sync_api import sync_playwright

from backend.launch import CHROMIUM, CHROMIUM_ARGS, DIST, serve_backend, ui_settings
from protocol.geo import LocalFrame
from protocol.plan_format import plan_feature

ROOT = Path(__file__).resolve().parent.parent

PASSWORD = secrets.token_urlsafe(18)  # per run: `mowfleet serve` refuses committed passwords
LAT0, LON0 = 46.0, 7.0
CLICK = "(sel) => { const t = performance.now(); document.querySelector(sel).click(); return t; }"
NEXT_PAINT = (
    "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(performance.now()))))"
)


FRAME = LocalFrame(LON0, LAT0)


def to_lonlat(x: float, y: float) -> list[float]:
    return list(FRAME.to_wgs84(x, y))


def synthetic_plan(side: float, cut: float, sample: float) -> list[dict]:
    """Headland rings, then north-south swaths joined by semicircular turns, in driving order."""
    feats: list[dict] = []

    def line(points, kind, cutting=True):
        coords = [to_lonlat(x, y) for x, y in points]
        feats.append(plan_feature(len(feats), kind, "forward", cutting, coords))

    for k in range(3):
        o = cut * (k + 0.5)
        corners = [(o, o), (side - o, o), (side - o, side - o), (o, side - o), (o, o)]
        ring = []
        for (x0, y0), (x1, y1) in itertools.pairwise(corners):
            n = max(1, int(math.hypot(x1 - x0, y1 - y0)))  # 1 m
            ring += [(x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n) for i in range(n)]
        line([*ring, ring[0]], "headland")
    inner0, inner1 = 3 * cut + cut / 2, side - 3 * cut - cut / 2
    x, north = inner0, True
    r = cut / 2
    turn_n = max(2, int(math.pi * r / 0.25))
    while x <= inner1:
        ya, yb = (inner0, inner1) if north else (inner1, inner0)
        n = max(1, int(abs(yb - ya) / sample))
        line([(x, ya + (yb - ya) * i / n) for i in range(n + 1)], "swath")
        if x + cut <= inner1:
            s = 1 if north else -1
            arc = [
                (x + r - r * math.cos(a), yb + s * r * math.sin(a))
                for a in (math.pi * i / turn_n for i in range(turn_n + 1))
            ]
            line(arc, "turn", cutting=False)
        x, north = x + cut, not north
    return feats


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--side", type=float, default=1000.0, help="field side in metres (1000: 100 ha)")
    ap.add_argument("--cut-width", type=float, default=2.4)
    ap.add_argument("--sample", type=float, default=5.0, help="point spacing along swaths, metres")
    ap.add_argument("--runs", type=int, default=4)
    args = ap.parse_args()
    if not (DIST / "index.html").exists():
        raise SystemExit("the UI is not built: run `make frontend`")

    feats = synthetic_plan(args.side, args.cut_width, args.sample)
    points = sum(len(f["geometry"]["coordinates"]) for f in feats)
    stats = {"path_length_m": 0.0, "swaths": sum(f["properties"]["kind"] == "swath" for f in feats)}
    ring = [
        to_lonlat(x, y) for x, y in [(0, 0), (args.side, 0), (args.side, args.side), (0, args.side), (0, 0)]
    ]

    with (
        tempfile.TemporaryDirectory() as data,
        serve_backend(Path(data), ui_settings(Path(data), PASSWORD)) as backend,
        sync_playwright() as pw,
    ):
        base = backend.base
        token = httpx.post(
            f"{base}/api/v1/auth/token", data={"username": "admin", "password": PASSWORD}
        ).json()
        headers = {"Authorization": f"Bearer {token['access_token']}"}
        field = {"name": "Bench 100 ha", "geometry": {"type": "Polygon", "coordinates": [ring]}}
        field_id = httpx.post(f"{base}/api/v1/fields", json=field, headers=headers).json()["id"]
        plan_id = [0]

        def answer(route):
            plan_id[0] += 1
            plan = {
                "id": plan_id[0],
                "field_id": field_id,
                "params": json.loads(route.request.post_data),
                "stats": stats,
                "geojson": {"type": "FeatureCollection", "features": feats},
            }
            route.fulfill(status=201, content_type="application/json", body=json.dumps(plan))

        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 900}, base_url=base)
        page.route(
            re.compile(r"/api/v1/fields/\d+/plans$"),
            lambda r: answer(r) if r.request.method == "POST" else r.fulfill(json=[]),
        )
        page.goto("/")
        page.get_by_test_id("login-user").fill("admin")
        page.get_by_test_id("login-password").fill(PASSWORD)
        page.get_by_test_id("login-submit").click()
        page.get_by_test_id("field-list").locator("li", has_text="Bench 100 ha").click()
        page.get_by_test_id("plan-field").click()

        build, click_to_paint, again = [], [], []
        for run in range(1, args.runs + 1):
            t0 = page.evaluate(CLICK, "[data-testid=plan-submit]")
            page.get_by_test_id("plan-stats").get_by_role(
                "heading", name=f"Plan {run}", exact=True
            ).wait_for()
            click_to_paint.append(page.evaluate(NEXT_PAINT) - t0)
            build.append(
                float(re.search(r"in (\d+) ms", page.get_by_test_id("plan-draw-info").inner_text())[1])
            )
            if run > 1:  # show the previous plan again: no network, parsing or fetching
                t0 = page.evaluate(CLICK, f"[data-plan-id='{run - 1}']")
                page.get_by_test_id("plan-stats").get_by_role(
                    "heading", name=f"Plan {run - 1}", exact=True
                ).wait_for()
                again.append(page.evaluate(NEXT_PAINT) - t0)
        browser.close()

    body = json.dumps({"type": "FeatureCollection", "features": feats}).encode()
    js = sorted((DIST / "assets").glob("*.js"), key=lambda p: p.stat().st_size)[-1]
    print(
        json.dumps(
            {
                "field_ha": args.side**2 / 1e4,
                "plan_points": points,
                "plan_features": len(feats),
                "plan_json_bytes": len(body),
                "layer_build_ms": {"best": min(build), "median": statistics.median(build)},
                "click_to_paint_ms": {
                    "best": round(min(click_to_paint), 1),
                    "median": round(statistics.median(click_to_paint), 1),
                },
                "show_again_ms": {"best": round(min(again), 1), "median": round(statistics.median(again), 1)}
                if again
                else None,
                "ui_bundle_js_gzip_bytes": len(gzip.compress(js.read_bytes())),
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
