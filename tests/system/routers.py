"""Zenoh routers as processes of their own (zenoh-python in router mode, as in the other system tests), so
that one can be SIGKILLed like a crashed host: `python -m tests.system.routers LISTEN [CONNECT...]` runs one
that listens on LISTEN and joins the routers at CONNECT (a mesh)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
from pathlib import Path

from backend.launch import stop_process
from protocol.zenoh_config import session_config

READY = "router ready"


class RouterProcess:
    def __init__(self, log_path: Path, listen: str, connect: list[str]) -> None:
        self.listen = listen
        self.log = log_path.open("ab")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "tests.system.routers", listen, *connect],
            stdout=subprocess.PIPE,
            stderr=self.log,
            text=True,
            cwd=Path(__file__).resolve().parents[2],
        )
        assert self.process.stdout is not None
        line = self.process.stdout.readline()  # blocks until it listens (or exits)
        assert line.strip() == READY, f"the router on {listen} did not start: {line!r}"

    def kill(self) -> None:
        """SIGKILL: its links end without a goodbye, as when its host dies."""
        self.process.send_signal(signal.SIGKILL)
        self.process.wait(10)

    def stop(self) -> None:
        stop_process(self.process)
        self.log.close()


def main(argv: list[str]) -> int:
    import zenoh

    listen, *connect = argv
    session = zenoh.open(session_config("router", listen=[listen], connect=connect))
    print(READY, flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    stop.wait()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
