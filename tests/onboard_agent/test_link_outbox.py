"""Events leave the agent in order, once each, whoever flushes the outbox (main loop or heartbeat)."""

import json
import threading
import time

from onboard_agent.link import AgentLink
from protocol.messages import Event, EventKind


class Matching:
    def __init__(self, matching: bool) -> None:
        self.matching = matching


class Recorder:
    """A publisher: what it sent, and whether a subscriber of the backend is matched."""

    def __init__(self, matching: bool = True):
        self.sent = []
        self.lock = threading.Lock()
        self.matching_status = Matching(matching)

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


def test_an_event_raised_before_the_backends_subscriber_is_matched_waits_for_it():
    """An alert raised at start, while the session does not know the backend's subscriber yet, is not lost
    and does not wait for the next event: it goes when the subscriber is matched."""
    link = AgentLink("m1", "tcp/127.0.0.1:1", core=None)
    pub = Recorder(matching=False)
    link._ev_pub = pub
    link.last_heartbeat = link.clock()
    link.publish_event(Event(mower_id="m1", boot="b", seq=1, t=0.0, kind=EventKind.alert, code="low_battery"))
    assert pub.sent == [] and len(link.outbox) == 1
    pub.matching_status = Matching(True)
    link._on_matching(pub.matching_status)
    deadline = time.monotonic() + 10
    while link.outbox and time.monotonic() < deadline:
        time.sleep(0.01)
    assert [json.loads(m)["code"] for m in pub.sent] == ["low_battery"] and not link.outbox
