"""The live hub's fan-out: a batch of messages to every client, in order, filtered by the mowers each
client follows; a client too slow to keep up is marked, not grown without bound."""

from __future__ import annotations

import asyncio
from concurrent.futures import ThreadPoolExecutor

from backend.fleet.hub import LiveHub, MessageQueue


def test_a_batch_reaches_each_client_in_order_and_filtered_by_its_mowers():
    hub = LiveHub()
    everyone, follower = hub.connect(), hub.connect()
    follower.mowers = {"m2"}
    hub.publish_batch([("a", "m1"), ("b", "m2"), ("c", None), ("d", "m2")])
    got = {
        name: [c.queue.get_nowait() for _ in range(c.queue.qsize())]
        for name, c in (("everyone", everyone), ("follower", follower))
    }
    assert got == {"everyone": ["a", "b", "c", "d"], "follower": ["b", "c", "d"]}
    assert hub.sent == 7


def test_a_client_that_falls_behind_is_marked_and_its_queue_stays_bounded():
    hub = LiveHub()
    slow = hub.connect()
    slow.queue = MessageQueue(maxsize=5)
    hub.publish_batch([(str(i), "m1") for i in range(4)])
    assert not slow.overflowed
    hub.publish_batch([(str(i), "m1") for i in range(4, 8)])  # 8 > 5
    assert slow.overflowed and slow.queue.qsize() == 4  # what it had; the batch that did not fit is not kept
    hub.publish_batch([("later", "m1")])
    assert slow.queue.qsize() == 4


def test_a_waiting_sender_wakes_once_for_a_batch():
    async def scenario() -> list[str]:
        q = MessageQueue()
        waiter = asyncio.create_task(q.get())
        await asyncio.sleep(0)
        q.put_many(["x", "y", "z"])
        first = await asyncio.wait_for(waiter, 5)
        return [first, *(q.get_nowait() for _ in range(q.qsize()))]

    # a loop of its own on a thread: the browser tests' Playwright keeps the main thread's loop running
    with ThreadPoolExecutor(1) as pool:
        assert pool.submit(asyncio.run, scenario()).result(10) == ["x", "y", "z"]
