"""Accounting, progress display, and the 429 pause that is shared only when the window is spent."""

from __future__ import annotations

import io
import math

import pytest
from egoloc_jax.orchestrator import (
    Accounting,
    FakeClock,
    ImagePart,
    Orchestrator,
    OrchestratorConfig,
    ProgressDisplay,
    RequestFailed,
    Role,
    VLMRequest,
    percentile,
)
from egoloc_jax.orchestrator.testserver import FaultServer, tiny_png


def request(i: int, role: Role = Role.CHECKER) -> VLMRequest:
    return VLMRequest(
        role,
        (ImagePart(tiny_png(8, 8, i)),),
        "s",
        (f"Target transition: contact {i}",),
        role.value,
        "1",
    )


def test_percentiles_nearest_rank() -> None:
    values = [float(v) for v in range(1, 101)]
    assert percentile(values, 50) == 50.0
    assert percentile(values, 90) == 90.0
    assert percentile(values, 99) == 99.0
    assert percentile(values, 100) == 100.0
    assert percentile([3.0], 99) == 3.0
    assert math.isnan(percentile([], 50))


def test_progress_is_off_without_a_tty_and_rate_limited_when_on() -> None:
    acc = Accounting()
    quiet = ProgressDisplay(acc, stream=io.StringIO())  # StringIO is not a TTY
    quiet.update(force=True)
    quiet.finish()
    assert not quiet.enabled and quiet.stream.getvalue() == ""
    stream = io.StringIO()
    shown = ProgressDisplay(acc, enabled=True, stream=stream, min_interval=3600.0)
    acc.role("checker").completed = 3
    for _ in range(100):
        shown.update()
    assert shown.draws == 1  # redrawn at most once per interval
    shown.finish()
    out = stream.getvalue()
    assert out.startswith("\r[vlm] 3/") and "role" in out and "checker" in out
    assert "\n" not in out.split("\r")[1].rstrip("\n").split("\n")[0]  # one line while live


async def test_counts_per_role_after_a_run() -> None:
    async with FaultServer(usage={"prompt_tokens": 50, "completion_tokens": 5}) as server:
        server.script("500")
        cfg = OrchestratorConfig(
            base_url=server.base_url,
            provider="vllm",
            model="gpt-4o",
            progress=False,
            clock=FakeClock(),
            seed=0,
        )
        async with Orchestrator(cfg) as orch:
            await orch.submit(request(1))  # one 500, then answered
            server.script("400")
            with pytest.raises(RequestFailed):
                await orch.submit(request(2, Role.LOCALIZER))  # 400
            await orch.submit(request(1))  # cache hit
            await orch.submit(request(3, Role.DISCRIMINATOR))
    table = orch.accounting.as_dict()
    checker = table["checker"]
    assert checker["completed"] == 2 and checker["requests"] == 1 and checker["cache_hits"] == 1
    assert checker["retries"] == 1 and checker["prompt_tokens"] == 50
    assert checker["usd"] == pytest.approx((50 * 2.5 + 5 * 10.0) / 1e6)
    assert table["localizer"]["errors"] == 1 and table["localizer"]["requests"] == 0
    assert table["total"]["completed"] == 3 and table["total"]["requests"] == 2
    assert not math.isnan(table["total"]["latency_p99_s"])
    assert "discriminator" in orch.summary()


@pytest.mark.parametrize(("remaining", "shared_pause"), [("0", True), ("40", False), (None, True)])
async def test_429_pauses_everyone_only_when_the_window_is_spent(
    remaining: str | None, shared_pause: bool
) -> None:
    clock = FakeClock()
    headers = "retry-after=20" + (
        f",x-ratelimit-remaining-requests={remaining}" if remaining else ""
    )
    async with FaultServer() as server:
        server.script(f"429:{headers}")
        cfg = OrchestratorConfig(
            base_url=server.base_url, provider="vllm", progress=False, clock=clock, seed=0
        )
        async with Orchestrator(cfg) as orch:
            result = await orch.submit(request(1))
    assert result.attempts == 2 and result.latency_s >= 20.0
    # The 429 came at virtual time 0: a shared pause holds every sender until 20 s.
    assert orch.rate.paused_until == (20.0 if shared_pause else -math.inf)


async def test_request_larger_than_tpm_is_refused_up_front() -> None:
    async with FaultServer() as server:
        cfg = OrchestratorConfig(base_url=server.base_url, provider="vllm", tpm=100, progress=False)
        async with Orchestrator(cfg) as orch:
            with pytest.raises(RequestFailed, match="tpm"):
                await orch.submit(request(1))
    assert server.hits == 0
