"""Free TCP ports on 127.0.0.1 that no other test of the run is handed, also when pytest-xdist runs the
suite in several worker processes at once.

Each worker takes its ports from a block of its own below the kernel's ephemeral range (32768-60999 on
Linux), so a port handed to a test can be taken neither by another worker nor by an outgoing connection
(those get ephemeral ports) in the moment between the hand-out and the server binding it. Within a block
the ports are handed out in turn from a random start, and each one is first checked to be free: two
runs of the suite side by side on one machine are unlikely to meet, and never get a port in use.
"""

from __future__ import annotations

import itertools
import os
import random
import socket
import threading

FIRST_PORT = 20000
BLOCK = 1000  # ports per worker: more than a run of the suite takes before it comes round again
MAX_WORKERS = 12  # FIRST_PORT + MAX_WORKERS * BLOCK stays below the ephemeral range


def worker_index() -> int:
    """0 for the main process, N for pytest-xdist's worker gwN."""
    name = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    return int(name.removeprefix("gw")) % MAX_WORKERS if name.startswith("gw") else 0


_lock = threading.Lock()
_block = FIRST_PORT + worker_index() * BLOCK
_turn = itertools.count(random.randrange(BLOCK))


def _is_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on and that this run hands to no one else."""
    with _lock:
        for _ in range(BLOCK):
            port = _block + next(_turn) % BLOCK
            if _is_free(port):
                return port
    raise RuntimeError(f"no free port in {_block}..{_block + BLOCK - 1}")
