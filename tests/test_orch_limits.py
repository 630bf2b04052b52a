"""The limiter, on a FakeClock: windows never exceeded, reconciliation, header adaptation,
priorities, and cancellation that leaks no capacity."""

from __future__ import annotations

import asyncio
import bisect

import pytest
from egoloc_jax.orchestrator import (
    ConcurrencyLimiter,
    FakeClock,
    LocalRateLimiter,
    SlidingWindowBucket,
)


def max_in_any_window(times: list[float], window: float = 60.0) -> int:
    ordered = sorted(times)
    return max(bisect.bisect_left(ordered, t + window) - i for i, t in enumerate(ordered))


async def test_fake_clock_advances_virtually_and_in_order() -> None:
    clock = FakeClock()
    woke: list[tuple[str, float]] = []

    async def sleeper(name: str, seconds: float) -> None:
        await clock.sleep(seconds)
        woke.append((name, clock.now()))

    await asyncio.gather(sleeper("b", 3600.0), sleeper("a", 10.0), sleeper("c", 10.0))
    assert woke == [("a", 10.0), ("c", 10.0), ("b", 3600.0)]


async def test_requests_per_minute_never_exceeded_in_any_window() -> None:
    clock = FakeClock()
    limiter = LocalRateLimiter(rpm=100, clock=clock)
    sent: list[float] = []

    async def one() -> None:
        await limiter.acquire(10)
        sent.append(clock.now())

    await asyncio.gather(*(one() for _ in range(450)))
    assert max_in_any_window(sent) <= 100
    # ... and not needlessly slow: 450 requests need exactly four more windows after the first.
    assert 240.0 <= max(sent) <= 241.0


async def test_tokens_per_minute_never_exceeded_and_large_request_rejected() -> None:
    clock = FakeClock()
    limiter = LocalRateLimiter(tpm=10_000, clock=clock)
    sent: list[tuple[float, int]] = []

    async def one(tokens: int) -> None:
        await limiter.acquire(tokens)
        sent.append((clock.now(), tokens))

    sizes = [700, 1500, 300, 2500] * 25
    await asyncio.gather(*(one(s) for s in sizes))
    sent.sort()
    for t0, _ in sent:
        assert sum(n for t, n in sent if t0 <= t < t0 + 60.0) <= 10_000
    with pytest.raises(ValueError, match="exceeds the per-window limit"):
        await limiter.acquire(10_001)


async def test_reconciliation_to_reported_usage() -> None:
    clock = FakeClock()
    limiter = LocalRateLimiter(tpm=10_000, clock=clock)
    permits = [await limiter.acquire(1000) for _ in range(10)]
    assert limiter.tokens.in_window(clock.now()) == pytest.approx(10_000)
    for p in permits:
        limiter.reconcile(p, 100)  # the endpoint billed far less than the estimate
    assert limiter.tokens.in_window(clock.now()) == pytest.approx(1000)
    await limiter.acquire(9000)  # fits now, without waiting
    assert clock.now() == 0.0
    # An under-estimate is corrected upwards and delays the next caller.
    limiter2 = LocalRateLimiter(tpm=10_000, clock=clock)
    permit = await limiter2.acquire(100)
    limiter2.reconcile(permit, 9_950)
    await limiter2.acquire(100)
    assert clock.now() >= 60.0


async def test_buckets_adapt_to_ratelimit_headers() -> None:
    clock = FakeClock()
    limiter = LocalRateLimiter(rpm=1000, tpm=None, clock=clock)
    limiter.observe_headers(
        {
            "x-ratelimit-limit-requests": "50",
            "x-ratelimit-remaining-requests": "0",
            "x-ratelimit-reset-requests": "2.5s",
            "x-ratelimit-limit-tokens": "30000",
            "x-ratelimit-remaining-tokens": "29000",
            "x-ratelimit-reset-tokens": "6m0s",
        }
    )
    assert limiter.requests.limit == 50  # the endpoint is stricter than the configuration
    assert limiter.tokens.limit == 30000  # unconfigured: adopted from the endpoint
    # Remaining 0, refilling 50 in 2.5 s: one request frees every 0.05 s.
    await limiter.acquire(10)
    assert clock.now() == pytest.approx(0.05, abs=1e-3)
    await limiter.acquire(10)
    assert clock.now() == pytest.approx(0.10, abs=1e-3)
    limiter.observe_headers({"x-ratelimit-limit-requests": "5000"})
    assert limiter.requests.limit == 1000  # never looser than configured


async def test_remaining_without_limit_waits_for_the_reset() -> None:
    clock = FakeClock()
    limiter = LocalRateLimiter(clock=clock)
    limiter.observe_headers(
        {"x-ratelimit-remaining-requests": "1", "x-ratelimit-reset-requests": "3s"}
    )
    await limiter.acquire(1)
    assert clock.now() == 0.0
    await limiter.acquire(1)
    assert clock.now() == pytest.approx(3.0, abs=1e-3)


async def test_pause_until_holds_every_sender() -> None:
    clock = FakeClock()
    limiter = LocalRateLimiter(clock=clock)
    limiter.pause_until(12.0)
    await asyncio.gather(limiter.acquire(1), limiter.acquire(1))
    assert clock.now() == pytest.approx(12.0, abs=1e-3)


async def test_margin_keeps_debits_longer_than_the_window() -> None:
    clock = FakeClock()
    limiter = LocalRateLimiter(rpm=2, clock=clock, margin=0.5)
    for _ in range(3):
        await limiter.acquire(1)
    assert clock.now() == pytest.approx(60.5, abs=1e-3)


def test_sliding_window_expiry_boundary() -> None:
    bucket = SlidingWindowBucket(2, window=60.0)
    bucket.debit(1, 0.0)
    bucket.debit(1, 10.0)
    assert bucket.wait_time(1, 30.0) == pytest.approx(30.0, abs=1e-3)
    assert bucket.wait_time(1, 60.0) == 0.0  # the debit at 0 has left the window [0, 60)


async def test_flood_of_low_priority_does_not_starve_high_priority() -> None:
    limiter = ConcurrencyLimiter(1)
    await limiter.acquire()
    order: list[str] = []

    async def worker(name: str, priority: int) -> None:
        async with limiter.slot(priority):
            order.append(name)
            await asyncio.sleep(0)

    tasks = [asyncio.create_task(worker(f"d{i}", 10)) for i in range(50)]
    await asyncio.sleep(0)
    tasks.append(asyncio.create_task(worker("checker", 30)))
    tasks.append(asyncio.create_task(worker("localizer", 20)))
    await asyncio.sleep(0)
    limiter.release()
    await asyncio.gather(*tasks)
    assert order[:2] == ["checker", "localizer"]
    assert order[2:] == [f"d{i}" for i in range(50)]  # FIFO within a priority
    assert limiter.in_use == 0


async def test_rate_limiter_serves_priorities_first() -> None:
    clock = FakeClock()
    limiter = LocalRateLimiter(rpm=5, clock=clock)
    order: list[str] = []

    async def one(name: str, priority: int) -> None:
        await limiter.acquire(1, priority)
        order.append(name)

    tasks = [asyncio.create_task(one(f"d{i}", 10)) for i in range(20)]
    await asyncio.sleep(0)
    tasks.append(asyncio.create_task(one("checker", 30)))
    await asyncio.gather(*tasks)
    # d0..d4 go at t=0; d5 holds the turn while it waits; the checker is next after it.
    assert order.index("checker") <= 6


async def test_cancelled_waiters_leak_no_capacity() -> None:
    limiter = ConcurrencyLimiter(3)
    for _ in range(3):
        await limiter.acquire(10)
    waiters = [asyncio.create_task(limiter.acquire(p)) for p in (10, 20, 30, 10)]
    await asyncio.sleep(0)
    assert limiter.waiting == 4
    # Cancel one waiter exactly as a permit is handed to it: it must pass the permit on.
    limiter.release()  # hands the permit to the priority-30 waiter
    waiters[2].cancel()
    for w in waiters[:2] + waiters[3:]:
        w.cancel()
    await asyncio.gather(*waiters, return_exceptions=True)
    for _ in range(2):
        limiter.release()
    assert limiter.in_use == 0 and limiter.waiting == 0
    # All three permits are usable again, without waiting.
    for _ in range(3):
        await asyncio.wait_for(limiter.acquire(), 1.0)
    assert limiter.in_use == 3


async def test_cancelled_rate_waiter_passes_the_turn() -> None:
    clock = FakeClock()
    limiter = LocalRateLimiter(rpm=1, clock=clock)
    await limiter.acquire(1)
    head = asyncio.create_task(limiter.acquire(1))  # holds the turn, sleeping 60 s
    behind = asyncio.create_task(limiter.acquire(1, priority=5))
    await asyncio.sleep(0)
    head.cancel()
    await asyncio.gather(head, return_exceptions=True)
    await asyncio.wait_for(behind, 5.0)  # it got the turn and its debit after the window
    assert clock.now() >= 60.0
