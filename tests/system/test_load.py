"""Load: 1000 mowers of telemetry at 5 Hz and 100 concurrent REST clients against one backend process.

The benchmark (bench/bench_fleet_ingest.py) runs the load; this test holds it to what a user needs:
no request fails, no sample is lost on the way in, into the database or out to the live map. The
latencies it measures are printed by the benchmark, not asserted here.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import _pg_database

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_fleet_ingest.py"


@pytest.fixture
def pg_url():
    """PostgreSQL, as the deployment runs it."""
    gen = _pg_database()
    yield next(gen)
    gen.close()


def test_a_thousand_mowers_and_a_hundred_api_clients(tmp_path, pg_url):
    out = tmp_path / "load.json"
    args = ["--mowers", "1000", "--seconds", "20", "--api-clients", "100", "--database", pg_url]
    run = subprocess.run(
        [sys.executable, BENCH, *args, "--json", out], capture_output=True, text=True, timeout=240
    )
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-4000:]
    print(run.stdout)
    r = json.loads(out.read_text())
    assert r["published"] == 1000 * 5 * 20
    assert r["ingested"] == r["published"] and r["invalid"] == 0
    assert r["stored"] == r["published"]
    assert r["websocket_received"] == r["published"]
    assert r["api_errors"] == 0
    assert r["api_requests"] >= 100 * 18  # every client kept polling about once a second
