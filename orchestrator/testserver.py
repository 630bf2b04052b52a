"""A small, scriptable OpenAI-compatible server for tests: real HTTP on 127.0.0.1.

It answers every chat-completions request with a valid answer for the role it infers from the
requested schema, unless a scripted fault is queued: a status (with headers and body), a dropped
connection, a malformed 200 body, a slow reply, or a given answer text. It records every request
it receives (body and headers), so tests can count HTTP calls and inspect what was sent.

    async with FaultServer() as server:
        server.script("500", "429:retry-after=1", "drop", "malformed", "ok")
        config = OrchestratorConfig(base_url=server.base_url, ...)
"""

from __future__ import annotations

import asyncio
import json
import struct
import zlib
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

from aiohttp import web

__all__ = ["Fault", "FaultServer", "default_answer", "tiny_png"]


@dataclass
class Fault:
    """One scripted reply. kind: ok | status | drop | malformed | slow | answer."""

    kind: str
    status: int = 200
    headers: Mapping[str, str] = field(default_factory=dict)
    body: str | None = None
    seconds: float = 0.0
    text: str | None = None
    usage: Mapping[str, Any] | None = None

    @classmethod
    def parse(cls, spec: str | Fault) -> Fault:
        """ "ok", "drop", "malformed", "slow:2.5", "500", "429:retry-after=1,retry-after-ms=20"."""
        if isinstance(spec, Fault):
            return spec
        head, _, rest = spec.partition(":")
        if head.isdigit():
            headers = dict(kv.split("=", 1) for kv in rest.split(",") if kv) if rest else {}
            return cls("status", status=int(head), headers=headers)
        if head == "slow":
            return cls("slow", seconds=float(rest or 1.0))
        if head in ("ok", "drop", "malformed"):
            return cls(head)
        raise ValueError(f"Fault.parse: unknown fault {spec!r}")


def tiny_png(width: int = 8, height: int = 8, value: int = 0) -> bytes:
    """A real, valid grey PNG of the given size (stdlib only), for requests in tests."""
    row = b"\x00" + bytes([value & 0xFF]) * width  # filter byte 0, then the pixels

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(row * height))
        + chunk(b"IEND", b"")
    )


def _schema_of(body: Mapping[str, Any]) -> Mapping[str, Any]:
    rf = body.get("response_format")
    if isinstance(rf, dict) and isinstance(rf.get("json_schema"), dict):
        return rf["json_schema"].get("schema", {})
    so = body.get("structured_outputs")
    if isinstance(so, dict) and isinstance(so.get("json"), dict):
        return so["json"]
    for key in ("guided_json", "format"):
        if isinstance(body.get(key), dict):
            return body[key]
    return {}


def default_answer(body: Mapping[str, Any]) -> str:
    """A valid answer for the role the requested schema implies."""
    props = _schema_of(body).get("properties", {})
    if "frame" in props:
        return json.dumps({"reasoning": "test server", "frame": 1})
    enum = props.get("answer", {}).get("enum", [])
    if "contact" in enum:
        return json.dumps({"reasoning": "test server", "answer": "contact"})
    return json.dumps({"reasoning": "test server", "answer": "yes"})


class FaultServer:
    def __init__(
        self,
        *,
        answer: Callable[[Mapping[str, Any]], str] = default_answer,
        usage: Mapping[str, Any] | None = None,
        headers: Mapping[str, str] | None = None,
        path: str = "/v1/chat/completions",
    ) -> None:
        self.answer = answer
        self.usage = (
            dict(usage) if usage is not None else {"prompt_tokens": 100, "completion_tokens": 10}
        )
        self.extra_headers = dict(headers or {})
        self.path = path
        self.faults: deque[Fault] = deque()
        self.received: list[dict[str, Any]] = []
        self.received_headers: list[dict[str, str]] = []
        self.in_flight = 0
        self.max_in_flight = 0
        self._runner: web.AppRunner | None = None
        self.port = 0

    def script(self, *specs: str | Fault) -> None:
        self.faults.extend(Fault.parse(s) for s in specs)

    @property
    def hits(self) -> int:
        return len(self.received)

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}/v1"

    async def start(self) -> str:
        app = web.Application()
        app.router.add_post(self.path, self._handle)
        self._runner = web.AppRunner(app, access_log=None, handler_cancellation=True)
        await self._runner.setup()
        site = web.TCPSite(self._runner, "127.0.0.1", 0)
        await site.start()
        server = site._server  # the bound socket tells the free port the OS chose
        assert server is not None
        self.port = server.sockets[0].getsockname()[1]
        return self.base_url

    async def stop(self) -> None:
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None

    async def __aenter__(self) -> FaultServer:
        await self.start()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.stop()

    async def _handle(self, request: web.Request) -> web.StreamResponse:
        body = await request.json()
        self.received.append(body)
        self.received_headers.append(dict(request.headers))
        fault = self.faults.popleft() if self.faults else Fault("ok")
        self.in_flight += 1
        self.max_in_flight = max(self.max_in_flight, self.in_flight)
        try:
            return await self._reply(request, body, fault)
        finally:
            self.in_flight -= 1

    async def _reply(
        self, request: web.Request, body: Mapping[str, Any], fault: Fault
    ) -> web.StreamResponse:
        if fault.kind == "slow":
            await asyncio.sleep(fault.seconds)
        if fault.kind == "drop":
            assert request.transport is not None
            request.transport.abort()  # the client sees the connection reset mid-exchange
            return web.Response(status=200)
        if fault.kind == "malformed":
            return web.Response(
                status=200, text='{"choices": [{"message": {"cont', content_type="application/json"
            )
        if fault.kind == "status":
            text = fault.body or json.dumps(
                {
                    "error": {
                        "message": f"scripted {fault.status}",
                        "type": "test",
                        "code": fault.status,
                    }
                }
            )
            return web.Response(
                status=fault.status,
                text=text,
                content_type="application/json",
                headers=dict(fault.headers),
            )
        text = (
            fault.text if fault.kind == "answer" and fault.text is not None else self.answer(body)
        )
        payload = {
            "id": f"chatcmpl-test-{len(self.received)}",
            "object": "chat.completion",
            "model": body.get("model", ""),
            "choices": [
                {
                    "index": 0,
                    "message": {"role": "assistant", "content": text},
                    "finish_reason": "stop",
                }
            ],
            "usage": dict(fault.usage if fault.usage is not None else self.usage),
        }
        return web.json_response(payload, headers={**self.extra_headers, **dict(fault.headers)})
