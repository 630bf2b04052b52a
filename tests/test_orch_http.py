"""The orchestrator against a real fault-injecting HTTP server on 127.0.0.1 (a free port):
retries, no retries, re-ask, cache, replay, single-flight and cancellation."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Any

import pytest
from egoloc_jax.orchestrator import (
    AnswerInvalid,
    CacheMiss,
    DecodingParams,
    FakeClock,
    ImagePart,
    Orchestrator,
    OrchestratorConfig,
    RequestFailed,
    RetryPolicy,
    Role,
    Timeouts,
    VLMRequest,
)
from egoloc_jax.orchestrator.testserver import Fault, FaultServer, tiny_png


def request(i: int = 0, role: Role = Role.DISCRIMINATOR, **kw: Any) -> VLMRequest:
    return VLMRequest(
        role=role,
        images=(ImagePart(tiny_png(64, 48, i % 256)),),
        system_text="You judge hand-object contact.",
        user_texts=(f"Target transition: contact\nclip {i}",),
        prompt_id=role.value,
        prompt_version="1",
        clip_id=f"clip{i}",
        metadata={"anchor": i},
        **kw,
    )


def config(server: FaultServer, **kw: Any) -> OrchestratorConfig:
    base: dict[str, Any] = dict(
        base_url=server.base_url,
        provider="vllm",
        concurrency=8,
        progress=False,
        seed=0,
        clock=FakeClock(),  # backoff sleeps are virtual: no test waits for real
        retry=RetryPolicy(max_attempts=5),
        timeouts=Timeouts(total=10.0, connect=5.0, sock_read=5.0),
    )
    base.update(kw)
    return OrchestratorConfig(**base)


@pytest.fixture
async def server() -> AsyncIterator[FaultServer]:
    async with FaultServer() as srv:
        yield srv


@pytest.mark.parametrize(
    "fault", ["500", "503", "429:retry-after=1", "408", "409", "drop", "malformed", "slow:1"]
)
async def test_transient_failures_are_retried(server: FaultServer, fault: str) -> None:
    server.script(fault)
    timeouts = Timeouts(total=5.0, connect=5.0, sock_read=0.3)
    async with Orchestrator(config(server, timeouts=timeouts)) as orch:
        result = await orch.submit(request())
    assert result.answer.answer == "contact"
    assert result.attempts == 2 and server.hits == 2
    assert orch.accounting.role("discriminator").retries == 1
    billed = fault in ("drop", "malformed", "slow:1")  # outcome unknown: may have been charged
    assert result.usage["requests"] == (2 if billed else 1)


@pytest.mark.parametrize("status", [400, 401, 403, 404, 422])
async def test_client_errors_are_not_retried(server: FaultServer, status: int) -> None:
    server.script(str(status))
    async with Orchestrator(config(server)) as orch:
        with pytest.raises(RequestFailed) as info:
            await orch.submit(request())
    assert info.value.status == status and info.value.attempts == 1
    assert server.hits == 1
    assert orch.accounting.role("discriminator").errors == 1


async def test_attempt_cap(server: FaultServer) -> None:
    server.script(*["500"] * 10)
    async with Orchestrator(config(server, retry=RetryPolicy(max_attempts=3))) as orch:
        with pytest.raises(RequestFailed, match="attempt cap 3"):
            await orch.submit(request())
    assert server.hits == 3


async def test_reask_once_on_invalid_answer(server: FaultServer) -> None:
    server.script(Fault("answer", text='{"answer": "maybe"}'))
    async with Orchestrator(config(server)) as orch:
        result = await orch.submit(request())
    assert result.answer.answer == "contact" and result.attempts == 2
    assert result.usage["requests"] == 2  # the re-ask is a billed request
    second = server.received[1]["messages"]
    assert [m["role"] for m in second] == ["system", "user", "assistant", "user"]
    assert second[2]["content"] == '{"answer": "maybe"}'
    assert "answer" in second[3]["content"]
    assert orch.accounting.role("discriminator").reasks == 1


async def test_second_invalid_answer_raises(server: FaultServer) -> None:
    server.script(Fault("answer", text="no json here"), Fault("answer", text='{"frame": 99}'))
    async with Orchestrator(config(server)) as orch:
        with pytest.raises(AnswerInvalid):
            await orch.submit(request())
    assert server.hits == 2


async def test_cache_hit_avoids_the_request_across_runs(server: FaultServer, tmp_path) -> None:
    cfg = config(server, cache_path=tmp_path / "cache.sqlite")
    async with Orchestrator(cfg) as orch:
        first = await orch.submit(request(1))
        again = await orch.submit(request(1))
    assert not first.cached and again.cached and server.hits == 1
    async with Orchestrator(cfg) as orch:  # a new run reads the same file
        third = await orch.submit(request(1))
        other_trial = await orch.submit(request(1, trial=1))
    assert third.cached and third.answer == first.answer and third.usage["requests"] == 0
    assert not other_trial.cached and server.hits == 2  # the trial index is part of the key


async def test_replay_serves_cache_and_errors_on_miss(server: FaultServer, tmp_path) -> None:
    path = tmp_path / "cache.sqlite"
    async with Orchestrator(config(server, cache_path=path)) as orch:
        await orch.submit(request(1))
    replay = OrchestratorConfig(base_url="", replay=True, cache_path=path, progress=False)
    async with Orchestrator(replay) as orch:
        hit = await orch.submit(request(1))
        with pytest.raises(CacheMiss):
            await orch.submit(request(2))
        decoding_changed = request(1, decoding=DecodingParams(temperature=0.5))
        with pytest.raises(CacheMiss):
            await orch.submit(decoding_changed)
    assert hit.cached and server.hits == 1


async def test_single_flight_makes_one_call(server: FaultServer) -> None:
    server.script("slow:0.3")
    async with Orchestrator(config(server)) as orch:
        results = await orch.submit_many([request(7)] * 5)
    assert server.hits == 1
    assert sum(not r.shared for r in results) == 1
    assert sum(r.usage["requests"] for r in results) == 1
    assert {r.answer for r in results} == {results[0].answer}
    assert orch.accounting.role("discriminator").shared == 4


async def test_single_flight_survives_the_leader_being_cancelled(server: FaultServer) -> None:
    server.script("slow:0.3")
    async with Orchestrator(config(server)) as orch:
        leader = asyncio.create_task(orch.submit(request(3)))
        await asyncio.sleep(0.05)
        follower = asyncio.create_task(orch.submit(request(3)))
        await asyncio.sleep(0.05)
        leader.cancel()
        result = await follower
    assert result.answer.answer == "contact" and server.hits == 1


async def test_priorities_end_to_end(server: FaultServer) -> None:
    cfg = config(server, rpm=20, concurrency=16)
    async with Orchestrator(cfg) as orch:
        flood = [asyncio.create_task(orch.submit(request(i))) for i in range(120)]
        # A few loop turns (not real time: the FakeClock jumps whenever all tasks wait on it) put
        # the flood in the queues, the first window's 20 on the wire, the 21st waiting on the rate.
        for _ in range(5):
            await asyncio.sleep(0)
        checker = asyncio.create_task(orch.submit(request(999, role=Role.CHECKER)))
        await asyncio.gather(checker, *flood)
    order = [m["messages"][1]["content"][0]["text"].endswith("clip 999") for m in server.received]
    # The first 20 went at once; the checker is at most the second request of the next window.
    assert order.index(True) <= 21, order.index(True)


async def test_cancelling_leaks_no_capacity_and_no_connection(server: FaultServer) -> None:
    server.script(*["slow:30"] * 12)
    async with Orchestrator(config(server, concurrency=4, rpm=1000)) as orch:
        tasks = [asyncio.create_task(orch.submit(request(i))) for i in range(10)]
        for _ in range(200):
            if server.in_flight == 4:
                break
            await asyncio.sleep(0.01)
        assert server.in_flight == 4 and orch.slots.in_use == 4 and orch.slots.waiting == 6
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        assert orch.slots.in_use == 0 and orch.slots.waiting == 0
        assert not orch._flights
        for _ in range(300):  # the server sees every cancelled request's connection close
            if server.in_flight == 0:
                break
            await asyncio.sleep(0.01)
        assert server.in_flight == 0
        server.faults.clear()
        # Full capacity is back: four concurrent requests through a four-connection pool.
        done = await asyncio.wait_for(orch.submit_many([request(i) for i in range(20, 24)]), 10)
        assert len(done) == 4
        assert orch.client.session.connector.limit == 4
