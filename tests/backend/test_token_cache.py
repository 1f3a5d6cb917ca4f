"""The cache of checked tokens never lets a revoked or expired token back in."""

import time

from backend.api.deps import CurrentUser
from backend.api.token_cache import TokenCache
from backend.auth import Role

OTTO = CurrentUser(username="otto", role=Role.operator, jti="j1")


def test_a_check_that_read_before_a_revocation_does_not_store_its_answer_after_it():
    cache = TokenCache()
    epoch = cache.epoch("otto")  # a request starts checking the token against the database ...
    cache.forget_user("otto")  # ... meanwhile an admin revokes otto's tokens ...
    cache.put("t1", OTTO, time.time() + 60, epoch)  # ... and the stale answer arrives
    assert cache.get("t1") is None


def test_revoking_forgets_every_cached_token_of_the_user_and_only_theirs():
    cache = TokenCache()
    vera = CurrentUser(username="vera", role=Role.viewer, jti="j2")
    cache.put("t1", OTTO, time.time() + 60, cache.epoch("otto"))
    cache.put("t2", vera, time.time() + 60, cache.epoch("vera"))
    assert cache.get("t1") == OTTO
    cache.forget_user("otto")
    assert cache.get("t1") is None
    assert cache.get("t2") == vera


def test_an_answer_lasts_no_longer_than_the_ttl_or_the_token():
    now = [100.0]  # the cache's clock, moved by the test: no pause of a loaded machine counts
    cache = TokenCache(ttl_s=1.0, clock=lambda: now[0])
    cache.put("t1", OTTO, time.time() + 60, 0)
    cache.put("t2", OTTO, time.time() - 1, 0)  # the token has expired
    now[0] += 0.95
    assert cache.get("t1") == OTTO
    assert cache.get("t2") is None
    now[0] += 0.1
    assert cache.get("t1") is None


def test_a_flood_of_distinct_tokens_does_not_grow_the_cache_without_bound():
    cache = TokenCache(max_entries=100)
    for i in range(1000):
        cache.put(f"t{i}", OTTO, time.time() + 60, 0)
    assert len(cache._entries) <= 100
