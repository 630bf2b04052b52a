"""The simulated VLM over real HTTP on 127.0.0.1: answers, usage, limits, faults and the log."""

from __future__ import annotations

import json
import urllib.request
from collections import Counter
from contextlib import asynccontextmanager

import aiohttp
import numpy as np
import pytest

from egoloc_jax.simvlm import (
    BackgroundSimVLM,
    SimVLMConfig,
    SimVLMConfigError,
    SimVLMServer,
    answered_counts,
    max_window_count,
    read_log,
    repeated_answers,
)
from egoloc_jax.simvlm.scenes import chat_body, compose_pair, draw_hand_scene, encode_data_url
from egoloc_jax.simvlm.usage import image_tokens

TOUCH_URL = encode_data_url(draw_hand_scene(0, seed=1))
TINY_URL = encode_data_url(draw_hand_scene(0, width=48, height=36, noise=0.0))


@asynccontextmanager
async def served(**options):
    server = SimVLMServer(SimVLMConfig(**options))
    base = await server.start()
    try:
        async with aiohttp.ClientSession() as session:
            yield server, base, session
    finally:
        await server.stop()


async def post(session, base, body, path="/chat/completions", **kw):
    headers = {"Authorization": "Bearer sk-never-logged"}
    async with session.post(base + path, json=body, headers=headers, **kw) as resp:
        return resp.status, {k.lower(): v for k, v in resp.headers.items()}, await resp.text()


def tiny_checker(k: int) -> dict:
    return chat_body("checker", [TINY_URL], target="contact", note=f"Request {k}")


async def test_answers_in_openai_shape_with_gpt4o_usage() -> None:
    async with served(error_scale=0.0) as (_, base, session):
        pair = compose_pair(draw_hand_scene(12), draw_hand_scene(0))
        body = chat_body("discriminator", [encode_data_url(pair)])
        status, _, text = await post(session, base, body)
        assert status == 200
        reply = json.loads(text)
        answer = json.loads(reply["choices"][0]["message"]["content"])
        assert answer["answer"] == "contact" and answer["reasoning"]
        assert reply["choices"][0]["finish_reason"] == "stop"
        usage = reply["usage"]
        texts = [body["messages"][0]["content"], body["messages"][1]["content"][0]["text"]]
        expected = sum(-(-len(t) // 4) for t in texts) + image_tokens(*pair.shape[1::-1]) + 9
        assert usage["prompt_tokens"] == expected
        content = reply["choices"][0]["message"]["content"]
        assert usage["completion_tokens"] == -(-len(content) // 4)
        assert usage["total_tokens"] == usage["prompt_tokens"] + usage["completion_tokens"]

        # The path without /v1 and the models list are served too.
        status, _, text = await post(session, base.removesuffix("/v1"), tiny_checker(0))
        assert status == 200
        async with session.get(base + "/models") as resp:
            assert (await resp.json())["data"][0]["id"] == "gpt-4o-sim"


async def test_contract_breaches_are_400_naming_the_field() -> None:
    async with served() as (_, base, session):
        status, _, text = await post(session, base, {"model": "m", "messages": []})
        assert status == 400 and json.loads(text)["error"]["param"] == "messages"
        bad = chat_body("checker", ["data:image/jpeg;base64,AAAA"], target="contact")
        status, _, text = await post(session, base, bad)
        assert status == 400 and "does not decode" in json.loads(text)["error"]["message"]


async def test_rate_limits_answer_429_with_retry_after_and_ratelimit_headers() -> None:
    async with served(rpm=3, tpm=100_000) as (_, base, session):
        statuses = []
        for k in range(4):
            status, headers, text = await post(session, base, tiny_checker(k))
            statuses.append(status)
            for name in ("requests", "tokens"):
                assert f"x-ratelimit-limit-{name}" in headers
                assert f"x-ratelimit-remaining-{name}" in headers
                assert f"x-ratelimit-reset-{name}" in headers
        assert statuses == [200, 200, 200, 429]
        assert headers["x-ratelimit-limit-requests"] == "3"
        assert headers["x-ratelimit-remaining-requests"] == "0"
        assert 1 <= int(headers["retry-after"]) <= 60
        assert 0 < int(headers["retry-after-ms"]) <= 60_000
        assert json.loads(text)["error"]["code"] == "rate_limit_exceeded"
    async with served(tpm=600) as (_, base, session):
        first, _, _ = await post(session, base, tiny_checker(0))
        second, headers, _ = await post(session, base, tiny_checker(1))
        assert (first, second) == (200, 429)
        assert int(headers["x-ratelimit-remaining-tokens"]) < 600


async def test_faults_appear_at_their_rates_and_malformed_bodies_are_malformed(tmp_path) -> None:
    log = tmp_path / "log.jsonl"
    rates = {"5xx": 0.10, "429": 0.05, "drop": 0.02, "malformed": 0.04}
    options = {f"fault_{k}": v for k, v in rates.items()}
    n = 500
    seen: Counter[str] = Counter()
    async with served(seed=7, log_path=log, **options) as (server, base, session):
        for k in range(n):
            try:
                status, _, text = await post(session, base, tiny_checker(k))
            except aiohttp.ServerDisconnectedError:
                seen["drop"] += 1
                continue
            if status in (500, 503):
                seen["5xx"] += 1
                assert "error" in json.loads(text)
            elif status == 429:
                seen["429"] += 1
            elif status == 200:
                try:
                    json.loads(text)
                except json.JSONDecodeError:
                    seen["malformed"] += 1
                else:
                    seen["ok"] += 1
        assert dict(server.stats.by_fault) == {k: v for k, v in seen.items() if k != "ok"}
    for kind, p in rates.items():
        sd = (n * p * (1 - p)) ** 0.5
        assert abs(seen[kind] - n * p) <= 4 * sd + 1, (kind, seen[kind])
    records = read_log(log)
    assert len(records) == n
    assert sum(answered_counts(log).values()) == seen["ok"]
    assert {r["fault"] for r in records} == set(rates) | {None}
    assert all(r["status"] is None for r in records if r["fault"] == "drop")
    assert "sk-never-logged" not in log.read_text()


async def test_faults_are_seeded_by_content_and_attempt(tmp_path) -> None:
    async def run(order):
        out = {}
        async with served(seed=3, fault_5xx=0.3) as (_, base, session):
            for k in order:
                out[(k, "a")] = (await post(session, base, tiny_checker(k)))[0]
            for k in order:  # second attempts
                out[(k, "b")] = (await post(session, base, tiny_checker(k)))[0]
        return out

    forward = await run(range(30))
    backward = await run(list(reversed(range(30))))
    assert forward == backward
    assert any(forward[(k, "a")] != forward[(k, "b")] for k in range(30))


async def test_slow_answers_outlast_a_client_timeout_and_are_logged_undelivered(tmp_path) -> None:
    log = tmp_path / "log.jsonl"
    async with served(fault_slow=1.0, slow_s=0.6, log_path=log) as (server, base, session):
        with pytest.raises(TimeoutError):
            await post(session, base, tiny_checker(0), timeout=aiohttp.ClientTimeout(total=0.2))
        import asyncio

        await asyncio.sleep(0.8)
        assert server.stats.answered_total == 0
    (record,) = read_log(log)
    assert record["fault"] == "slow" and record["answered"] is False


def test_log_helpers_count_repeats_and_windows(tmp_path) -> None:
    records = [
        {"hash": "a", "answered": True, "t": 0.0},
        {"hash": "a", "answered": False, "t": 1.0},
        {"hash": "b", "answered": True, "t": 2.0},
        {"hash": "b", "answered": True, "t": 70.0},
    ]
    assert answered_counts(records) == Counter({"a": 1, "b": 2})
    assert repeated_answers(records) == {"b": 2}
    assert max_window_count([0.0, 10.0, 59.9, 60.0, 61.0]) == 4  # [10, 70)
    assert max_window_count(list(np.arange(0, 120, 0.1))) == 600


def test_background_server_for_sync_callers_and_loopback_only() -> None:
    with BackgroundSimVLM(SimVLMConfig(error_scale=0.0)) as sim:
        assert sim.base_url.startswith("http://127.0.0.1:")
        data = json.dumps(chat_body("checker", [TOUCH_URL], target="contact")).encode()
        req = urllib.request.Request(
            sim.base_url + "/chat/completions",
            data=data,
            headers={"Content-Type": "application/json"},
        )
        with urllib.request.urlopen(req, timeout=30) as resp:
            content = json.loads(resp.read())["choices"][0]["message"]["content"]
        assert json.loads(content)["answer"] == "yes"
    with pytest.raises(SimVLMConfigError, match="loopback"):
        SimVLMConfig(host="0.0.0.0")
    SimVLMConfig(host="0.0.0.0", allow_non_loopback=True)  # only when asked explicitly
    with pytest.raises(SimVLMConfigError, match="sum"):
        SimVLMConfig(fault_5xx=0.6, fault_drop=0.6)


def test_latency_is_lognormal_around_the_median_and_seeded() -> None:
    server = SimVLMServer(SimVLMConfig(latency_ms=100.0, latency_sigma=0.5, seed=2))
    draws = [server._latency_s(f"k{i}", 1) for i in range(2000)]
    assert np.median(draws) == pytest.approx(0.100, rel=0.08)
    assert np.percentile(draws, 84) / np.median(draws) == pytest.approx(np.exp(0.5), rel=0.1)
    assert draws == [server._latency_s(f"k{i}", 1) for i in range(2000)]
    assert SimVLMServer(SimVLMConfig())._latency_s("k", 1) == 0.0


def test_cli_serves_on_a_free_port_and_prints_its_url(tmp_path) -> None:
    import subprocess
    import sys

    log = tmp_path / "cli.jsonl"
    proc = subprocess.Popen(
        [sys.executable, "-m", "egoloc_jax", "sim-vlm", "--port", "0", "--log", str(log)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        base = proc.stdout.readline().strip()
        assert base.startswith("http://127.0.0.1:") and base.endswith("/v1")
        data = json.dumps(tiny_checker(0)).encode()
        req = urllib.request.Request(
            base + "/chat/completions", data=data, headers={"Content-Type": "application/json"}
        )
        with urllib.request.urlopen(req, timeout=30) as resp:
            assert resp.status == 200
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    assert sum(answered_counts(log).values()) == 1
