"""Load: 1000 mowers of telemetry at 5 Hz and 100 concurrent REST clients against one backend process.

The benchmark (bench/bench_fleet_ingest.py) runs the load; this test holds it to what a user needs on any
machine: every sample the publisher sent is read back from the database and reached the live map, no
request failed and every REST client was answered. How fast (requests per second, latencies, CPU) is the
benchmark's table, never asserted here: machines differ in speed, and CI may be loaded.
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


@pytest.mark.timeout(900)
def test_a_thousand_mowers_and_a_hundred_api_clients(tmp_path, pg_url):
    out = tmp_path / "load.json"
    # 10 s: every flush, snapshot round and REST poll of a longer run, 50,000 samples to account for
    args = ["--mowers", "1000", "--seconds", "10", "--api-clients", "100", "--baseline-seconds", "0"]
    # a request is an error if it fails, not if a loaded machine answers it late: how late is the table's
    args += ["--api-timeout", "300"]
    run = subprocess.run(
        [sys.executable, BENCH, *args, "--database", pg_url, "--json", out],
        capture_output=True,
        text=True,
        timeout=900,  # generous: a loaded machine is slower, never wrong
    )
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-4000:]
    print(run.stdout)
    r = json.loads(out.read_text())
    assert r["published"] == 1000 * 5 * 10
    # loss counted against what was published, by (mower, boot, seq) read back from the database
    assert r["lost_in_database"] == 0, r
    assert r["not_published_but_stored"] == 0 and r["stored_twice"] == 0, r
    assert r["lost_on_websocket"] == 0, r
    assert r["invalid"] == 0
    assert r["api_errors"] == 0, r
    assert r["api_clients_answered"] == r["api_clients"] == 100, r
