"""Events leave the agent in order, once each, whoever flushes the outbox (main loop or heartbeat)."""

import json
import threading
import time

from onboard_agent.link import AgentLink
from protocol.messages import Event, EventKind


class Recorder:
    def __init__(self):
        self.sent = []
        self.lock = threading.Lock()

    def put(self, payload):
        with self.lock:
            self.sent.append(payload)
        time.sleep(0)  # let the other thread in


def test_concurrent_flushes_send_every_event_once_in_order():
    link = AgentLink("m1", "tcp/127.0.0.1:1", core=None)
    pub = Recorder()
    link._ev_pub = pub
    link.last_heartbeat = link.clock()
    errors = []

    def publish(tag):
        try:
            for i in range(300):
                link.publish_event(
                    Event(mower_id="m1", boot="b", seq=i, t=0.0, kind=EventKind.info, code=tag)
                )
                if i % 50 == 0:
                    link._flush_outbox()
        except Exception as exc:  # the race this guards against raised IndexError here
            errors.append(exc)

    threads = [threading.Thread(target=publish, args=(tag,)) for tag in ("a", "b")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(pub.sent) == 600 and not link.outbox
    for tag in ("a", "b"):
        seqs = [m["seq"] for m in map(json.loads, pub.sent) if m["code"] == tag]
        assert seqs == list(range(300))  # every one, once, in order
