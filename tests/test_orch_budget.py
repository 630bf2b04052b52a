"""The budget: it stops new work cleanly, lets in-flight work finish, and bills timeout retries."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest
from egoloc_jax.orchestrator import (
    Budget,
    BudgetExhausted,
    BudgetLimits,
    FakeClock,
    ImagePart,
    Orchestrator,
    OrchestratorConfig,
    PriceTable,
    Role,
    Timeouts,
    VLMRequest,
)
from egoloc_jax.orchestrator.budget import DEFAULT_PRICES
from egoloc_jax.orchestrator.testserver import FaultServer, tiny_png


def request(i: int) -> VLMRequest:
    return VLMRequest(
        Role.DISCRIMINATOR,
        (ImagePart(tiny_png(16, 16, i)),),
        "s",
        (f"Target transition: contact or separation {i}",),
        "disc",
        "1",
    )


def config(server: FaultServer, **kw: Any) -> OrchestratorConfig:
    return OrchestratorConfig(
        base_url=server.base_url, provider="vllm", progress=False, clock=FakeClock(), seed=0, **kw
    )


def test_price_table() -> None:
    assert DEFAULT_PRICES.price("gpt-4o").input_per_m == 2.50
    assert DEFAULT_PRICES.price("gpt-4o").output_per_m == 10.00
    assert DEFAULT_PRICES.price("gpt-4o-2024-11-20") == DEFAULT_PRICES.price("gpt-4o")
    assert DEFAULT_PRICES.cost("gpt-4o", 1_000_000, 100_000) == pytest.approx(3.50)
    assert DEFAULT_PRICES.price("no-such-model") is None


def test_reservations_draw_down_and_release() -> None:
    budget = Budget(BudgetLimits(requests=3, tokens=1000))
    r1 = budget.reserve(1, 400, 0.0)
    r2 = budget.reserve(1, 400, 0.0)
    with pytest.raises(BudgetExhausted, match="tokens"):
        budget.reserve(1, 400, 0.0)
    budget.charge(1, 100, 0.0, r1)  # used less than estimated
    budget.release(r1)
    budget.release(r1)  # idempotent
    assert budget.spent["tokens"] == 100 and budget.reserved["tokens"] == 400
    budget.reserve(1, 400, 0.0)
    with pytest.raises(BudgetExhausted, match="requests"):
        budget.reserve(1, 1, 0.0)
    budget.release(r2)


async def test_budget_stops_new_work() -> None:
    async with FaultServer() as server:
        async with Orchestrator(config(server, budget=BudgetLimits(requests=3))) as orch:
            for i in range(3):
                await orch.submit(request(i))
            with pytest.raises(BudgetExhausted, match="requests"):
                await orch.submit(request(3))
            cached = await orch.submit(request(0))  # a cache hit costs nothing: still served
    assert cached.cached and server.hits == 3


async def test_in_flight_work_finishes_when_the_budget_is_reached() -> None:
    async with FaultServer() as server:
        server.script("slow:0.2", "slow:0.2")
        async with Orchestrator(config(server, budget=BudgetLimits(requests=2))) as orch:
            results = await orch.submit_many([request(i) for i in range(5)], return_exceptions=True)
    done = [r for r in results if not isinstance(r, BaseException)]
    refused = [r for r in results if isinstance(r, BudgetExhausted)]
    assert len(done) == 2 and len(refused) == 3 and server.hits == 2
    assert orch.budget.spent["requests"] == 2 and orch.budget.reserved["requests"] == 0


async def test_submit_many_waits_for_admitted_work_before_raising() -> None:
    async with FaultServer() as server:
        server.script("slow:0.2")
        async with Orchestrator(config(server, budget=BudgetLimits(requests=1))) as orch:
            with pytest.raises(BudgetExhausted):
                await orch.submit_many([request(i) for i in range(3)])
            assert orch.accounting.role("discriminator").completed == 1  # it finished
    assert server.hits == 1


async def test_timeout_retry_is_billed() -> None:
    async with FaultServer() as server:
        server.script("slow:2")
        cfg = config(
            server,
            budget=BudgetLimits(requests=1),
            timeouts=Timeouts(total=5.0, connect=5.0, sock_read=0.2),
        )
        async with Orchestrator(cfg) as orch:
            result = await orch.submit(request(0))  # admitted; its retry runs past the budget
            assert result.attempts == 2 and result.usage["requests"] == 2
            assert orch.budget.spent["requests"] == 2
            with pytest.raises(BudgetExhausted):
                await orch.submit(request(1))
    assert server.hits == 2


async def test_usd_budget_with_prices() -> None:
    prices = PriceTable(
        {"sim": DEFAULT_PRICES.price("gpt-4o")}  # type: ignore[dict-item]
    )
    async with FaultServer(usage={"prompt_tokens": 1000, "completion_tokens": 100}) as server:
        cfg = config(server, model="sim", prices=prices, budget=BudgetLimits(usd=0.02))
        async with Orchestrator(cfg) as orch:
            spent_results = []
            with pytest.raises(BudgetExhausted, match="usd"):
                for i in range(100):
                    spent_results.append(await orch.submit(request(i)))
    # $0.0035 a request as billed; the estimate (max_tokens 300 of output) admits fewer at the end.
    assert 3 <= len(spent_results) <= 5
    assert spent_results[0].usage["usd"] == pytest.approx(0.0035)
    assert orch.budget.spent["usd"] <= 0.02 + 1e-12


async def test_usd_budget_needs_a_price() -> None:
    from egoloc_jax.orchestrator import ConfigError

    async with FaultServer() as server:
        with pytest.raises(ConfigError, match="prices"):
            async with Orchestrator(config(server, model="unpriced", budget=BudgetLimits(usd=1.0))):
                pass


async def test_cancelled_submission_releases_its_reservation() -> None:
    async with FaultServer() as server:
        server.script("slow:30")
        async with Orchestrator(config(server, budget=BudgetLimits(requests=1))) as orch:
            task = asyncio.create_task(orch.submit(request(0)))
            for _ in range(200):
                if server.in_flight:
                    break
                await asyncio.sleep(0.01)
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
            assert orch.budget.reserved["requests"] == 0
