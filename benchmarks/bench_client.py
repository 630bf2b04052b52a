"""The orchestrator's client overhead and throughput, beside the reference code's sequential calls.

    python -m benchmarks.bench_client [--requests 1000] [--concurrency 8 64 256] [--repeats 3]

The simulated VLM runs in its own process (`egoloc sim-vlm --port 0`) with no latency (unless
`--latency-ms` is given), no limits and no faults, so this process's CPU time is the client's alone. Requests are small checker requests
with distinct contents (a 64 x 48 picture and a text nonce), so the server's own work stays small.

Two patterns send the same requests:
- reference: what the official implementation does, one call at a time with a new HTTP client
  (a new aiohttp session) per call;
- orchestrator: `Orchestrator.submit` for all requests at once, at each concurrency given, with its
  SQLite cache in a temporary file (every answer is committed) and with an in-memory cache.

Reported per pattern: requests per second (wall), client CPU ms per request (process time / requests)
and the server's CPU ms per request (from /proc, when available), as medians over repeats, and the
ratios against the reference. Each repeat uses fresh contents, so no answer comes from the cache.
On a shared 2-core machine the server competes with the client for the cores: quote the ratios.
Figures obtained with the simulated VLM measure the pipeline, not GPT-4o.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["main"]

MODEL = "gpt-4o"
KEY_ENV = "EGOLOC_BENCH_KEY"  # a placeholder for the local simulated server only


def _requests(n: int, tag: str) -> list[Any]:
    import cv2
    from egoloc_jax.orchestrator import ImagePart, Role, VLMRequest

    from egoloc_jax.simvlm.scenes import draw_hand_scene

    out = []
    for i in range(n):
        rgb = draw_hand_scene(12 * (i % 2), width=64, height=48, seed=i, noise=3.0)
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        if not ok:
            raise RuntimeError("OpenCV could not encode a JPEG")
        out.append(
            VLMRequest(
                role=Role.CHECKER,
                images=(ImagePart(buf.tobytes()),),
                system_text="You check proposed contact frames (client benchmark).",
                user_texts=("Target transition: contact", "Layout: one frame", f"Nonce {tag}:{i}."),
                prompt_id="bench",
                prompt_version="1",
            )
        )
    return out


def _server_cpu(pid: int) -> float | None:
    """utime + stime of a process, in seconds (Linux /proc)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


async def _reference(base_url: str, requests: list[Any]) -> None:
    import aiohttp
    from egoloc_jax.orchestrator import get_profile

    profile = get_profile("openai")
    url = base_url.rstrip("/") + "/chat/completions"
    headers = profile.headers(os.environ[KEY_ENV])
    for request in requests:
        body = request.chat_body(profile, MODEL)
        async with aiohttp.ClientSession() as session:
            async with session.post(url, json=body, headers=headers) as resp:
                reply = await resp.json()
        text = reply["choices"][0]["message"]["content"]
        request.answer_schema.validate(text)


async def _orchestrated(
    base_url: str, requests: list[Any], concurrency: int, cache_path: Path | None
) -> None:
    from egoloc_jax.orchestrator import Orchestrator, OrchestratorConfig

    config = OrchestratorConfig(
        base_url=base_url,
        model=MODEL,
        api_key_env=KEY_ENV,
        concurrency=concurrency,
        cache_path=cache_path,
        progress=False,
    )
    async with Orchestrator(config) as orch:
        results = await orch.submit_many(requests)
    if any(r.cached for r in results):
        raise RuntimeError("bench_client: a fresh request was served from the cache")


def _measure(run: Any, n: int, server_pid: int) -> dict[str, float]:
    s0 = _server_cpu(server_pid)
    c0, w0 = time.process_time(), time.perf_counter()
    asyncio.run(run())
    c1, w1 = time.process_time(), time.perf_counter()
    s1 = _server_cpu(server_pid)
    out = {"rps": n / (w1 - w0), "client_cpu_ms": 1000.0 * (c1 - c0) / n}
    if s0 is not None and s1 is not None:
        out["server_cpu_ms"] = 1000.0 * (s1 - s0) / n
    return out


def _median(rows: list[dict[str, float]]) -> dict[str, float]:
    return {k: round(statistics.median(r[k] for r in rows), 3) for k in rows[0]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.bench_client",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--requests", type=int, default=1000, help="per run (default 1000)")
    parser.add_argument("--reference-requests", type=int, default=300, help="per reference run")
    parser.add_argument("--concurrency", type=int, nargs="+", default=[8, 64, 256])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--latency-ms",
        type=float,
        default=0.0,
        help="the server's median latency (default 0; e.g. 200 shows what concurrency buys)",
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args(argv)
    os.environ.setdefault(KEY_ENV, "simulated-server-placeholder")

    command = [sys.executable, "-m", "egoloc_jax", "sim-vlm", "--port", "0"]
    command += ["--latency-ms", str(args.latency_ms)]
    server = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        if server.stdout is None:
            raise SystemExit("bench_client: no pipe to the simulated VLM")
        base_url = server.stdout.readline().strip()
        if not base_url.startswith("http://127.0.0.1:"):
            raise SystemExit(f"bench_client: the simulated VLM did not start ({base_url!r})")
        rng_tag = iter(range(1_000_000))

        def fresh(n: int) -> list[Any]:
            return _requests(n, f"{os.getpid()}-{next(rng_tag)}")

        # Warm-up: imports, connection setup, the server's first requests.
        asyncio.run(_orchestrated(base_url, fresh(50), 8, None))
        asyncio.run(_reference(base_url, fresh(20)))

        figures: dict[str, dict[str, float]] = {}
        rows = []
        for _ in range(args.repeats):
            reqs = fresh(args.reference_requests)
            rows.append(_measure(lambda r=reqs: _reference(base_url, r), len(reqs), server.pid))
        figures["reference: sequential, new session per call"] = _median(rows)
        for conc in args.concurrency:
            for cache_kind in ("sqlite", "memory"):
                rows = []
                for _ in range(args.repeats):
                    reqs = fresh(args.requests)
                    with tempfile.TemporaryDirectory() as tmp:
                        path = Path(tmp) / "cache.sqlite" if cache_kind == "sqlite" else None
                        rows.append(
                            _measure(
                                lambda r=reqs, p=path, c=conc: _orchestrated(base_url, r, c, p),
                                len(reqs),
                                server.pid,
                            )
                        )
                figures[f"orchestrator: concurrency {conc}, {cache_kind} cache"] = _median(rows)
    finally:
        server.terminate()
        server.wait(timeout=30)

    ref = figures["reference: sequential, new session per call"]
    best_name = max(
        (k for k in figures if k.startswith("orchestrator")), key=lambda k: figures[k]["rps"]
    )
    print(
        f"simulated VLM, latency {args.latency_ms:g} ms, no limits, no faults; "
        "figures measure the client, not GPT-4o"
    )
    print(
        f"{'pattern':48s} {'req/s':>8s} {'client CPU ms/req':>18s} {'server CPU ms/req':>18s} {'rate x':>7s} {'CPU /':>6s}"
    )
    for name, f in figures.items():
        server_cpu = f"{f['server_cpu_ms']:.2f}" if "server_cpu_ms" in f else "n/a"
        print(
            f"{name:48s} {f['rps']:8.1f} {f['client_cpu_ms']:18.2f} {server_cpu:>18s} "
            f"{f['rps'] / ref['rps']:7.2f} {ref['client_cpu_ms'] / f['client_cpu_ms']:6.2f}"
        )
    print(f"highest sustained rate: {figures[best_name]['rps']:.0f} req/s ({best_name}), "
          f"{figures[best_name]['rps'] / ref['rps']:.1f}x the reference")  # fmt: skip
    if args.json is not None:
        args.json.write_text(json.dumps({"figures": figures, "best": best_name}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
