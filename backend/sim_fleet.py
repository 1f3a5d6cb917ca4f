"""Simulated mowers started by `mowfleet serve`: real agent processes (`mower-agent run --sim`) over Zenoh."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

from sqlalchemy.orm import Session, sessionmaker

from backend import audit
from backend.config import Settings
from backend.db.models import MowerRecord
from protocol.geo import LocalFrame

log = logging.getLogger("mowfleet.sim")


def sim_ids(n: int) -> list[str]:
    return [f"sim-{i}" for i in range(1, n + 1)]


def register(session_factory: sessionmaker[Session], ids: list[str]) -> None:
    """Simulated mowers are registered and approved (they are ours)."""
    with session_factory() as db:
        for mid in ids:
            m = db.get(MowerRecord, mid)
            if m is None:
                db.add(MowerRecord(id=mid, name=f"Simulated mower {mid.split('-')[-1]}", approved=True))
                audit.record(db, "system", "mower.register", mid, detail="simulated mower, approved")
            elif not m.approved:
                m.approved = True
        db.commit()


class SimFleet:
    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.procs: list[subprocess.Popen] = []

    def start(self) -> None:
        s = self.settings
        lon0, lat0 = s.sim_home
        frame = LocalFrame(lon0, lat0)
        logs = s.data_dir / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        for k, mid in enumerate(sim_ids(s.sim_mowers)):
            lon, lat = frame.to_wgs84(5.0 * k, 0.0)  # parked 5 m apart
            cmd = [
                sys.executable,
                "-m",
                "onboard_agent.cli",
                "run",
                "--id",
                mid,
                "--sim",
                "--zenoh",
                s.zenoh_listen if s.zenoh_mode == "peer" else s.zenoh_connect,
                "--time-scale",
                f"{s.sim_time_scale:g}",
                "--state-dir",
                str(s.data_dir / "agents"),
                "--home",
                f"{lon:.8f},{lat:.8f}",
                "--seed",
                str(k + 1),
            ]
            if s.sim_battery_pct is not None:
                cmd += ["--battery-pct", f"{s.sim_battery_pct:g}"]
            out = (logs / f"{mid}.log").open("ab")
            self.procs.append(subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, cwd=Path.cwd()))
            log.info("started simulated mower %s (pid %s)", mid, self.procs[-1].pid)

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        self.procs.clear()
