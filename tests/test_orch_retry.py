"""Backoff on a FakeClock: bounds, cap, jitter, and Retry-After / retry-after-ms honoured."""

from __future__ import annotations

import email.utils
import random

import pytest
from egoloc_jax.orchestrator import (
    FakeClock,
    ImagePart,
    Orchestrator,
    OrchestratorConfig,
    RequestFailed,
    RetryPolicy,
    Role,
    VLMRequest,
    parse_duration,
    parse_retry_after,
)
from egoloc_jax.orchestrator.retry import is_retryable_status
from egoloc_jax.orchestrator.testserver import FaultServer, tiny_png


def request() -> VLMRequest:
    return VLMRequest(
        Role.LOCALIZER, (ImagePart(tiny_png()),), "s", ("Target transition: contact",), "loc", "1"
    )


def test_retryable_statuses() -> None:
    assert all(is_retryable_status(s) for s in (408, 409, 429, 500, 502, 503, 504, 599))
    assert not any(is_retryable_status(s) for s in (200, 400, 401, 403, 404, 413, 422))


def test_backoff_bounds_grow_then_cap_and_jitter_stays_inside() -> None:
    policy = RetryPolicy(base_delay=0.5, max_delay=8.0, multiplier=2.0, jitter=0.5)
    highs = [policy.backoff_bounds(n)[1] for n in range(1, 9)]
    assert highs == [0.5, 1.0, 2.0, 4.0, 8.0, 8.0, 8.0, 8.0]
    assert policy.backoff_bounds(10_000) == (4.0, 8.0)  # no overflow for huge attempt numbers
    rng = random.Random(1)
    for n in range(1, 9):
        low, high = policy.backoff_bounds(n)
        draws = [policy.delay(n, None, rng) for _ in range(500)]
        assert all(low <= d <= high for d in draws)
        assert max(draws) - min(draws) > 0.8 * (high - low)  # really jittered, over the range
    no_jitter = RetryPolicy(base_delay=1.0, max_delay=4.0, jitter=0.0)
    assert [no_jitter.delay(n, None, rng) for n in (1, 2, 3, 4)] == [1.0, 2.0, 4.0, 4.0]


def test_retry_after_is_honoured_and_bounded() -> None:
    policy = RetryPolicy(jitter=0.5, max_retry_after=60.0)
    rng = random.Random(0)
    for _ in range(200):
        d = policy.delay(1, 7.0, rng)
        assert d is not None and 7.0 <= d <= 7.0 * 1.05
    assert policy.delay(1, 3600.0, rng) is None  # a daily quota: give up, do not hang


def test_parse_retry_after_forms() -> None:
    assert parse_retry_after({"Retry-After": "12"}) == 12.0
    assert parse_retry_after({"retry-after-ms": "1500", "Retry-After": "9"}) == 1.5
    wall = 1_700_000_000.0
    date = email.utils.formatdate(wall + 30, usegmt=True)
    assert parse_retry_after({"Retry-After": date}, wall_now=lambda: wall) == pytest.approx(30.0)
    assert parse_retry_after({"Retry-After": "soon"}) is None
    assert parse_retry_after({}) is None


def test_parse_duration_forms() -> None:
    assert parse_duration("1s") == 1.0
    assert parse_duration("6m0s") == 360.0
    assert parse_duration("20ms") == pytest.approx(0.02)
    assert parse_duration("1h2m3.5s") == pytest.approx(3723.5)
    assert parse_duration("0.75") == 0.75
    assert parse_duration("junk") is None


@pytest.mark.parametrize(
    ("fault", "low", "high"),
    [
        ("429:Retry-After=7", 7.0, 7.35),
        ("503:retry-after-ms=1500", 1.5, 1.575),
        ("429:retry-after-ms=250,Retry-After=9", 0.25, 0.27),
    ],
)
async def test_orchestrator_waits_as_the_server_asks(fault: str, low: float, high: float) -> None:
    clock = FakeClock()
    async with FaultServer() as server:
        server.script(fault)
        cfg = OrchestratorConfig(
            base_url=server.base_url, provider="vllm", progress=False, clock=clock, seed=3
        )
        async with Orchestrator(cfg) as orch:
            result = await orch.submit(request())
    assert result.attempts == 2
    backoffs = [s for s in clock.sleeps if s > 0]
    assert len(backoffs) == 1 and low <= backoffs[0] <= high
    assert clock.now() >= low


async def test_orchestrator_backoff_without_hint_is_capped_and_jittered() -> None:
    clock = FakeClock()
    policy = RetryPolicy(max_attempts=7, base_delay=1.0, max_delay=4.0, jitter=0.5)
    async with FaultServer() as server:
        server.script(*["500"] * 6)
        cfg = OrchestratorConfig(
            base_url=server.base_url,
            provider="vllm",
            progress=False,
            clock=clock,
            seed=5,
            retry=policy,
        )
        async with Orchestrator(cfg) as orch:
            result = await orch.submit(request())
    assert result.attempts == 7 and server.hits == 7
    waits = [s for s in clock.sleeps if s > 0]
    assert len(waits) == 6
    for n, w in enumerate(waits, start=1):
        low, high = policy.backoff_bounds(n)
        assert low <= w <= high
    assert max(waits) <= 4.0


async def test_injected_rng_drives_the_jitter() -> None:
    policy = RetryPolicy(max_attempts=4, base_delay=1.0, max_delay=4.0, jitter=1.0)
    waits = []
    for _ in range(2):
        clock = FakeClock()
        async with FaultServer() as server:
            server.script("500", "502", "503")
            cfg = OrchestratorConfig(
                base_url=server.base_url,
                provider="vllm",
                progress=False,
                clock=clock,
                retry=policy,
                rng=random.Random(42),
            )
            async with Orchestrator(cfg) as orch:
                await orch.submit(request())
        waits.append([s for s in clock.sleeps if s > 0])
    expected_rng = random.Random(42)
    expected = [policy.delay(n, None, expected_rng) for n in (1, 2, 3)]
    assert waits[0] == waits[1] == expected


async def test_retry_after_beyond_limit_fails_fast() -> None:
    async with FaultServer() as server:
        server.script("429:Retry-After=86400")
        cfg = OrchestratorConfig(
            base_url=server.base_url, provider="vllm", progress=False, clock=FakeClock()
        )
        async with Orchestrator(cfg) as orch:
            with pytest.raises(RequestFailed, match="max_retry_after"):
                await orch.submit(request())
    assert server.hits == 1
