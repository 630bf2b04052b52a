"""The simulated VLM's HTTP server: OpenAI-compatible chat completions on 127.0.0.1.

Per request, in order: parse and judge it (400 if it breaks the contract), maybe inject a 429, apply
the RPM/TPM windows (a genuine 429), wait the emulated latency, then maybe inject a 5xx, a dropped
connection, a malformed 200 body or a slow answer; else answer. Faults and latency are drawn from
(seed, content hash, attempt), the answer from (seed, content hash) alone, so a retried request gets
the same answer and a rerun gets the same faults.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from aiohttp import web

from egoloc_jax.simvlm.config import SimVLMConfig
from egoloc_jax.simvlm.errors import ErrorModel, uniform
from egoloc_jax.simvlm.images import ImageDecodeError, decode_data_url
from egoloc_jax.simvlm.judge import Judgement, judge_request
from egoloc_jax.simvlm.perception import PerceptionParams
from egoloc_jax.simvlm.ratelimit import LimitDecision, SlidingWindowLimiter
from egoloc_jax.simvlm.request import ParsedRequest, RequestError, content_hash, parse_request
from egoloc_jax.simvlm.requestlog import RequestLog
from egoloc_jax.simvlm.usage import completion_tokens, prompt_tokens

__all__ = ["FAULTS", "BackgroundSimVLM", "ServerStats", "SimVLMServer"]

log = logging.getLogger("egoloc_jax.simvlm")

# Order of the bands on one uniform draw, so the faults are exclusive and hit their rates exactly.
FAULTS = ("429", "5xx", "drop", "malformed", "slow")


@dataclass
class ServerStats:
    """Live counters, for in-process callers (tests, the load test)."""

    received: int = 0
    by_status: Counter[str] = field(default_factory=Counter)
    by_fault: Counter[str] = field(default_factory=Counter)
    answered: Counter[str] = field(default_factory=Counter)  # content hash -> valid 200 answers
    answer_times: list[float] = field(default_factory=list)

    @property
    def answered_total(self) -> int:
        return sum(self.answered.values())


def _error_body(message: str, kind: str, code: str | None = None, param: str | None = None) -> str:
    return json.dumps({"error": {"message": message, "type": kind, "param": param, "code": code}})


class SimVLMServer:
    """The simulated VLM, importable: `base_url = await server.start()`, then `await server.stop()`."""

    def __init__(
        self,
        config: SimVLMConfig | None = None,
        *,
        perception: PerceptionParams | None = None,
        clock: Callable[[], float] = time.monotonic,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        self.config = config or SimVLMConfig()
        self.errors = ErrorModel.from_config(self.config)
        self.perception = perception or PerceptionParams()
        self.limiter = SlidingWindowLimiter(self.config.rpm, self.config.tpm, clock=clock)
        self.stats = ServerStats()
        self._wall = wall_clock
        self._attempts: Counter[str] = Counter()
        self._log = RequestLog(self.config.log_path)
        self._runner: web.AppRunner | None = None
        self._base_url: str | None = None
        self._pool = ThreadPoolExecutor(max(1, self.config.workers), thread_name_prefix="simvlm")

    @property
    def base_url(self) -> str:
        if self._base_url is None:
            raise RuntimeError("SimVLMServer.base_url: the server is not started")
        return self._base_url

    def app(self) -> web.Application:
        app = web.Application(client_max_size=64 * 1024 * 1024)
        app.router.add_post("/v1/chat/completions", self._chat)
        app.router.add_post("/chat/completions", self._chat)
        app.router.add_get("/v1/models", self._models)
        app.router.add_get("/models", self._models)
        return app

    async def start(self) -> str:
        """Bind (port 0 picks a free one) and return the base URL, e.g. http://127.0.0.1:P/v1."""
        self._runner = web.AppRunner(
            self.app(), access_log=None, handle_signals=False, shutdown_timeout=1.0
        )
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.config.host, self.config.port)
        await site.start()
        server = site._server
        sockets = getattr(server, "sockets", None) or []
        port = sockets[0].getsockname()[1] if sockets else self.config.port
        host = self.config.host if ":" not in self.config.host else f"[{self.config.host}]"
        self._base_url = f"http://{host}:{port}/v1"
        return self._base_url

    async def stop(self) -> None:
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None
        self._pool.shutdown(wait=True)
        self._log.close()

    def _judge(self, parsed: ParsedRequest, key: str) -> Judgement:
        images = [decode_data_url(p.url, field=p.field) for p in parsed.images]
        return judge_request(parsed, key, self.errors, self.perception, images)

    async def _models(self, request: web.Request) -> web.Response:
        return web.json_response(
            {
                "object": "list",
                "data": [
                    {"id": self.config.model, "object": "model", "created": 0, "owned_by": "simvlm"}
                ],
            }
        )

    def _draw_fault(self, key: str, attempt: int) -> str | None:
        u = uniform(self.config.seed, f"{key}:{attempt}", "fault")
        edge = 0.0
        for name in FAULTS:
            edge += getattr(self.config, f"fault_{name}")
            if u < edge:
                return name
        return None

    def _latency_s(self, key: str, attempt: int) -> float:
        if self.config.latency_ms <= 0:
            return 0.0
        u = uniform(self.config.seed, f"{key}:{attempt}", "latency")
        u = min(max(u, 1e-12), 1 - 1e-12)
        z = _normal_quantile(u)
        return self.config.latency_ms / 1000.0 * math.exp(self.config.latency_sigma * z)

    def _record(self, rec: dict[str, Any], status: int | None, fault: str | None, ok: bool) -> None:
        rec.update(status=status, fault=fault, answered=ok, t_done=self._wall())
        self.stats.by_status[str(status)] += 1
        if fault:
            self.stats.by_fault[fault] += 1
        if ok:
            self.stats.answered[rec["hash"]] += 1
            self.stats.answer_times.append(rec["t_done"])
        self._log.write(rec)

    def _respond(
        self,
        rec: dict[str, Any],
        status: int,
        text: str,
        limits: LimitDecision,
        fault: str | None,
        ok: bool = False,
        extra: dict[str, str] | None = None,
    ) -> web.Response:
        headers = limits.headers()
        if extra:
            headers.update(extra)
        self._record(rec, status, fault, ok)
        return web.Response(
            status=status, text=text, content_type="application/json", headers=headers
        )

    async def _chat(self, request: web.Request) -> web.StreamResponse:
        arrived = self._wall()
        self.stats.received += 1
        raw = await request.read()
        rec: dict[str, Any] = {"t": arrived, "hash": None, "attempt": 1, "role": None}
        try:
            body = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            rec["hash"] = content_hash(raw.decode("latin-1"))
            msg = f"body: not valid JSON ({exc})"
            return self._respond(
                rec, 400, _error_body(msg, "invalid_request_error"), self.limiter.peek(), None
            )
        key = content_hash(body)
        self._attempts[key] += 1
        attempt = self._attempts[key]
        rec.update(hash=key, attempt=attempt)

        try:
            parsed = parse_request(body)
            rec["role"] = parsed.role
            # Decoding and perception release the GIL (OpenCV, NumPy): a few threads keep the
            # event loop free and let the server use more than one core.
            judgement = await asyncio.get_running_loop().run_in_executor(
                self._pool, self._judge, parsed, key
            )
        except (RequestError, ImageDecodeError) as exc:
            return self._respond(
                rec,
                400,
                _error_body(str(exc), "invalid_request_error", param=exc.field),
                self.limiter.peek(),
                None,
            )
        except Exception:  # a bug of ours: logged, answered 500, and still one log line
            log.exception("simulated VLM: judging request %s failed", key[:16])
            msg = "The simulated VLM failed while judging this request."
            return self._respond(
                rec, 500, _error_body(msg, "server_error"), self.limiter.peek(), "internal"
            )
        content = judgement.content()
        usage = _usage(parsed.texts, parsed.images, judgement, parsed.message_count, content)
        rec.update(
            prompt_tokens=usage["prompt_tokens"], completion_tokens=usage["completion_tokens"]
        )

        fault = self._draw_fault(key, attempt)
        if fault == "429":
            retry = 0.5 + uniform(self.config.seed, f"{key}:{attempt}", "retry-after")
            limits = self.limiter.peek()
            extra = {
                "retry-after": str(math.ceil(retry)),
                "retry-after-ms": str(round(retry * 1000)),
            }
            msg = "Rate limit reached (injected fault). Please try again shortly."
            body_429 = _error_body(msg, "requests", "rate_limit_exceeded")
            return self._respond(rec, 429, body_429, limits, "429", extra=extra)

        limits = self.limiter.acquire(usage["total_tokens"])
        if not limits.allowed:
            if limits.reason == "too_large":
                msg = f"Request too large: {usage['total_tokens']} tokens > {self.config.tpm} TPM."
            else:
                limit = self.config.rpm if limits.reason == "requests" else self.config.tpm
                msg = f"Rate limit reached for {limits.reason} per min (limit {limit})."
            body_429 = _error_body(msg, limits.reason or "requests", "rate_limit_exceeded")
            return self._respond(rec, 429, body_429, limits, "ratelimit")

        delay = self._latency_s(key, attempt)
        if fault == "slow":
            delay += self.config.slow_s
        if delay > 0:
            await asyncio.sleep(delay)

        if fault == "5xx":
            if uniform(self.config.seed, f"{key}:{attempt}", "5xx-kind") < 0.5:
                status, msg, kind = (
                    500,
                    "The server had an error processing your request.",
                    "server_error",
                )
            else:
                status, msg, kind = (
                    503,
                    "The engine is currently overloaded.",
                    "service_unavailable",
                )
            return self._respond(rec, status, _error_body(msg, kind), limits, "5xx")
        if fault == "drop":
            if request.transport is not None:
                request.transport.abort()
            self._record(rec, None, "drop", False)
            return web.Response(status=500)  # never written: the connection is gone

        reply = {
            "id": f"chatcmpl-sim-{key[:24]}",
            "object": "chat.completion",
            "created": int(arrived),
            "model": parsed.model or self.config.model,
            "system_fingerprint": "simvlm-1",
            "choices": [
                {
                    "index": 0,
                    "message": {"role": "assistant", "content": content, "refusal": None},
                    "logprobs": None,
                    "finish_reason": "stop",
                }
            ],
            "usage": usage,
        }
        text = json.dumps(reply)
        if fault == "malformed":
            cut = 8 + int(uniform(self.config.seed, f"{key}:{attempt}", "cut") * (len(text) - 16))
            return self._respond(rec, 200, text[:cut], limits, "malformed")
        if request.transport is None or request.transport.is_closing():
            self._record(rec, None, fault or "client_gone", False)
            return web.Response(status=200)
        return self._respond(rec, 200, text, limits, fault, ok=True)


def _usage(
    texts: tuple[str, ...],
    images: tuple[Any, ...],
    judgement: Judgement,
    message_count: int,
    content: str,
) -> dict[str, int]:
    sized = [
        (w, h, part.detail) for (w, h), part in zip(judgement.image_sizes, images, strict=True)
    ]
    p = prompt_tokens(texts, sized, message_count)
    c = completion_tokens(content)
    return {"prompt_tokens": p, "completion_tokens": c, "total_tokens": p + c}


def _normal_quantile(u: float) -> float:
    """Inverse standard normal CDF (Acklam's rational approximation, |error| < 1.2e-9)."""
    a = (-39.69683028665376, 220.9460984245205, -275.9285104469687, 138.3577518672690,
         -30.66479806614716, 2.506628277459239)  # fmt: skip
    b = (-54.47609879822406, 161.5858368580409, -155.6989798598866, 66.80131188771972,
         -13.28068155288572)  # fmt: skip
    c = (-0.007784894002430293, -0.3223964580411365, -2.400758277161838, -2.549732539343734,
         4.374664141464968, 2.938163982698783)  # fmt: skip
    d = (0.007784695709041462, 0.3224671290700398, 2.445134137142996, 3.754408661907416)
    lo = 0.02425
    if u < lo:
        q = math.sqrt(-2 * math.log(u))
        num = ((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]
        return num / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1)
    if u > 1 - lo:
        return -_normal_quantile(1 - u)
    q = u - 0.5
    r = q * q
    num = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
    return num / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1)


class BackgroundSimVLM:
    """Runs a SimVLMServer on its own event loop in a daemon thread, for synchronous callers.

    with BackgroundSimVLM(SimVLMConfig(seed=1)) as sim:
        post_to(sim.base_url + "/chat/completions")
    """

    def __init__(self, config: SimVLMConfig | None = None, **server_kwargs: Any) -> None:
        self.server = SimVLMServer(config, **server_kwargs)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: Exception | None = None
        self._stop: asyncio.Event | None = None

    @property
    def base_url(self) -> str:
        return self.server.base_url

    def _main(self) -> None:
        async def serve() -> None:
            self._stop = asyncio.Event()
            try:
                await self.server.start()
            except Exception as exc:  # handed to the starting thread, which re-raises it
                self._error = exc
                self._ready.set()
                return
            self._ready.set()
            await self._stop.wait()
            await self.server.stop()

        self._loop = asyncio.new_event_loop()
        try:
            self._loop.run_until_complete(serve())
        finally:
            self._loop.close()

    def start(self) -> str:
        self._thread = threading.Thread(target=self._main, name="simvlm", daemon=True)
        self._thread.start()
        self._ready.wait(timeout=30)
        if self._error is not None:
            raise self._error
        if not self._ready.is_set():
            raise RuntimeError("BackgroundSimVLM: the server did not start within 30 s")
        return self.base_url

    def stop(self) -> None:
        if self._loop is not None and self._stop is not None and self._thread is not None:
            if self._thread.is_alive():
                self._loop.call_soon_threadsafe(self._stop.set)
            self._thread.join(timeout=30)
        self._thread = None

    def __enter__(self) -> BackgroundSimVLM:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
