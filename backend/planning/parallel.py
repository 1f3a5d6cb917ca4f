"""The shortlisted swath angles of a large field planned side by side, one in a worker process; and a
long list of independent pieces of work (the edge passes' candidates) shared with that worker.

Planning one angle of a 100 ha field takes a second or more; the second angle goes to a worker process
while this one plans the first. Small fields (under :data:`PARALLEL_MIN_AREA_M2`) are planned here, one
angle after the other: a worker would cost more than it saves. The worker is started once (a fork server
with the planner preloaded, so that it is safe in a process that runs threads) and kept for later plans.
Each angle's plan is the same wherever it is made, so the result does not depend on which process made
which plan. :func:`shared_map` gives the worker the second half of a list in chunks and works through
the first half here; the chunks the worker has not begun by then are done here too (from the last), so
a worker that is slow to start costs nothing.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from typing import TYPE_CHECKING, Any, TypeVar

from shapely.geometry.base import BaseGeometry

from backend.planning.types import PlanParams

if TYPE_CHECKING:
    from backend.planning.planner import FieldPlan

#: fields at least this large have their second candidate angle planned in a worker
PARALLEL_MIN_AREA_M2 = 200_000.0
#: MOWFLEET_PLANNER_WORKERS=0 keeps every plan in the calling process
WORKERS_ENV = "MOWFLEET_PLANNER_WORKERS"
#: lists at least this long are shared with the worker by :func:`shared_map`, in chunks of this size
SHARE_MIN_ITEMS = 48
SHARE_CHUNK = 12

T = TypeVar("T")
R = TypeVar("R")

_pool: ProcessPoolExecutor | None = None
_lock = threading.Lock()


def _executor() -> ProcessPoolExecutor | None:
    global _pool
    if os.environ.get(WORKERS_ENV, "1") == "0" or (os.cpu_count() or 1) < 2:
        return None
    with _lock:
        if _pool is None:
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(["backend.planning.planner"])
            _pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx)
        return _pool


def _plan_in_worker(
    field: BaseGeometry, params: PlanParams, pattern: str, angle: float, passes: int
) -> FieldPlan:
    from backend.planning.planner import plan_once

    return plan_once(field, params, pattern, angle, passes)


def plan_angles(
    field: BaseGeometry,
    params: PlanParams,
    pattern: str,
    angles: list[float],
    passes: int,
    plan_once: Callable[..., FieldPlan],
) -> list[tuple[float, FieldPlan]]:
    """(angle, :func:`plan_once` result) for every angle, in the order given."""
    pool = _executor() if len(angles) > 1 and field.area >= PARALLEL_MIN_AREA_M2 else None
    if pool is None:
        return [(a, plan_once(field, params, pattern, a, passes)) for a in angles]
    futures: list[Future[FieldPlan]] = []
    try:
        futures += [pool.submit(_plan_in_worker, field, params, pattern, a, passes) for a in angles[1:]]
    except RuntimeError:  # the pool was shut down (interpreter exit): plan here
        return [(a, plan_once(field, params, pattern, a, passes)) for a in angles]
    out = [(angles[0], plan_once(field, params, pattern, angles[0], passes))]
    for a, fut in zip(angles[1:], futures, strict=True):
        try:
            out.append((a, fut.result()))
        except Exception:  # a worker that died (killed, out of memory): the plan is made here instead
            _forget(pool)
            out.append((a, plan_once(field, params, pattern, a, passes)))
    return out


def _forget(pool: ProcessPoolExecutor) -> None:
    """A broken pool is not used again; the next large field starts a new worker."""
    global _pool
    with _lock:
        if _pool is pool:
            _pool = None
    pool.shutdown(wait=False, cancel_futures=True)


def shared_map(
    items: Sequence[T],
    local: Callable[[Sequence[T]], list[R]],
    remote: Callable[..., list[R]],
    args: tuple[Any, ...],
    min_items: int | None = None,
    chunk: int | None = None,
) -> list[R]:
    """``local(items)``, its results in order, with the second half of ``items`` handed in chunks to the
    worker as ``remote(*args, chunk)`` (a module-level function that must give what ``local`` gives)
    when the list is long (``min_items``, default :data:`SHARE_MIN_ITEMS`; chunks of ``chunk``, default
    :data:`SHARE_CHUNK`) and a worker may be used."""
    size = chunk or SHARE_CHUNK
    pool = _executor() if len(items) >= (min_items or SHARE_MIN_ITEMS) else None
    if pool is None:
        return local(items)
    half = len(items) // 2
    chunks = [items[i : i + size] for i in range(half, len(items), size)]
    try:
        futures = [pool.submit(remote, *args, chunk) for chunk in chunks]
    except RuntimeError:  # the pool was shut down (interpreter exit)
        return local(items)
    out = local(items[:half])
    done: list[list[R] | None] = [None] * len(chunks)
    for i in range(len(chunks) - 1, -1, -1):  # what the worker has not begun is done here, from the end
        if not futures[i].cancel():
            break
        done[i] = local(chunks[i])
    for i, fut in enumerate(futures):
        if done[i] is None:
            try:
                done[i] = fut.result()
            except Exception:  # a worker that died: the rest is done here
                _forget(pool)
                done[i] = local(chunks[i])
    return out + [r for part in done if part is not None for r in part]
