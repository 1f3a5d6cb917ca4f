"""Which telemetry makes the backend ask a mower's status for its vehicle profile, and how often."""

from __future__ import annotations

import asyncio
import itertools

from backend.config import Settings
from backend.fleet import intake, profile_questions
from backend.fleet.hub import LiveHub
from backend.fleet.service import FleetService


def _payload(mower_id: str, boot: str, seq: int) -> bytes:
    return (
        f'{{"v":1,"mower_id":"{mower_id}","boot":"{boot}","seq":{seq},"t":{1000.0 + seq},'
        f'"lon":8.5,"lat":47.3}}'
    ).encode()


def _questions(monkeypatch, script) -> list[tuple[float, str]]:
    """Runs `script(ingest)` with a clock it sets; returns (clock, mower id) of every status question.
    The mower never answers: each question ends unanswered when the next turn of the loop comes."""
    fleet = FleetService(Settings(), session_factory=None, hub=LiveHub())
    clock = [100.0]
    monkeypatch.setattr(intake.time, "monotonic", lambda: clock[0])
    asked: list[tuple[float, str]] = []

    async def query_profile(mower_id: str) -> None:
        asked.append((clock[0], mower_id))

    fleet.profiles.query = query_profile

    async def run() -> None:
        async def ingest(at: float, mower_id: str, boot: str, seq: int, alive: bool = True) -> None:
            clock[0] = at
            fleet.state.mower(mower_id).alive = alive
            fleet.intake.ingest_batch([(mower_id, _payload(mower_id, boot, seq))])
            for _ in range(3):
                await asyncio.sleep(0)  # the question's task runs and ends

        await script(ingest)

    asyncio.run(run())
    return asked


def test_an_unanswered_mower_is_asked_less_and_less_often_and_a_new_boot_at_once(monkeypatch):
    async def script(ingest) -> None:
        for k in range(160):  # 4 Hz for 40 s
            await ingest(100.0 + 0.25 * k, "m1", "boot-a", k)
        await ingest(140.5, "m1", "boot-b", 0)  # the agent restarted
        await ingest(140.75, "m1", "boot-b", 1)

    asked = _questions(monkeypatch, script)
    assert [t for t, _ in asked] == [100.0, 105.0, 115.0, 135.0, 140.5]


def test_the_wait_between_questions_stops_growing_at_a_minute(monkeypatch):
    async def script(ingest) -> None:
        for k in range(600):  # one sample a second for 10 min
            await ingest(100.0 + k, "m1", "boot-a", k)

    asked = [t for t, _ in _questions(monkeypatch, script)]
    waits = [b - a for a, b in itertools.pairwise(asked)]
    assert waits[:4] == [5.0, 10.0, 20.0, 40.0]
    assert set(waits[4:]) == {profile_questions.PROFILE_RETRY_MAX_S}


def test_a_mower_that_is_not_there_is_not_asked_until_it_is(monkeypatch):
    async def script(ingest) -> None:
        for k in range(50):  # telemetry with no liveliness token: no question
            await ingest(100.0 + 0.25 * k, "m1", "boot-a", k, alive=False)
        await ingest(110.0, "m1", "boot-a", 50, alive=True)

    assert _questions(monkeypatch, script) == [(110.0, "m1")]


def test_one_question_at_a_time(monkeypatch):
    fleet = FleetService(Settings(), session_factory=None, hub=LiveHub())
    clock = [100.0]
    monkeypatch.setattr(intake.time, "monotonic", lambda: clock[0])
    asked: list[float] = []

    async def run() -> None:
        release = asyncio.Event()

        async def query_profile(mower_id: str) -> None:
            asked.append(clock[0])
            await release.wait()  # a question still on its way (a slow mower, a long time-out)

        fleet.profiles.query = query_profile
        fleet.state.mower("m1").alive = True
        for k in range(100):  # 20 s of telemetry while the first question is unanswered
            clock[0] = 100.0 + 0.25 * k
            fleet.intake.ingest_batch([("m1", _payload("m1", "boot-a", k))])
            await asyncio.sleep(0)
        release.set()
        await asyncio.sleep(0)

    asyncio.run(run())
    assert asked == [100.0]
