"""`egoloc sim-vlm`: serve the simulated VLM (OpenAI-compatible chat completions) on 127.0.0.1.

It judges hand-object contact from the pixels of each request, with seeded errors that grow with the
grid size, reports GPT-4o-like token usage, and can emulate rate limits, latency and faults. Figures
obtained with it describe the pipeline, not GPT-4o. Port 0 picks a free port; the first line printed
is the base URL.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sim-vlm",
        help="serve the simulated VLM (OpenAI-compatible) on 127.0.0.1",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = parser.add_argument
    add("--host", default="127.0.0.1", help="bind address (default 127.0.0.1; loopback only)")
    add("--port", type=int, default=8765, help="port (default 8765; 0 = a free port)")
    add(
        "--allow-non-loopback",
        action="store_true",
        help="allow binding an address other than loopback (off by default)",
    )
    add("--seed", type=int, default=0, help="seed of every error and fault draw (default 0)")
    add("--model", default="gpt-4o-sim", help="model name it reports (default gpt-4o-sim)")
    add(
        "--error-scale",
        type=float,
        default=1.0,
        help="multiplies every role's error rate; 0 = no injected error (default 1)",
    )
    add("--discriminator-error", type=float, default=0.10, help="base rate (default 0.10)")
    add("--localizer-error", type=float, default=0.15, help="rate at 2x2, grows with tiles (0.15)")
    add("--checker-error", type=float, default=0.10, help="base rate (default 0.10)")
    add("--latency-ms", type=float, default=0.0, help="median lognormal latency (default 0)")
    add("--latency-sigma", type=float, default=0.5, help="log-space spread of latency (0.5)")
    add("--rpm", type=int, default=0, help="requests per minute limit (default 0 = none)")
    add("--tpm", type=int, default=0, help="tokens per minute limit (default 0 = none)")
    add("--fault-5xx", type=float, default=0.0, help="probability of a 500/503 answer")
    add("--fault-429", type=float, default=0.0, help="probability of an injected 429")
    add("--fault-drop", type=float, default=0.0, help="probability of a dropped connection")
    add("--fault-malformed", type=float, default=0.0, help="probability of a malformed 200 body")
    add("--fault-slow", type=float, default=0.0, help="probability of a slow answer")
    add("--slow-s", type=float, default=90.0, help="extra seconds of a slow answer (default 90)")
    add("--log", type=Path, default=None, help="JSONL request log (one line per request)")
    add("--workers", type=int, default=2, help="threads that decode and judge pictures (2)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import asyncio

    from egoloc_jax.simvlm import SimVLMConfig, SimVLMConfigError, SimVLMServer

    try:
        config = SimVLMConfig(
            host=args.host,
            port=args.port,
            allow_non_loopback=args.allow_non_loopback,
            model=args.model,
            seed=args.seed,
            error_scale=args.error_scale,
            discriminator_error=args.discriminator_error,
            localizer_error=args.localizer_error,
            checker_error=args.checker_error,
            latency_ms=args.latency_ms,
            latency_sigma=args.latency_sigma,
            rpm=args.rpm,
            tpm=args.tpm,
            fault_5xx=args.fault_5xx,
            fault_429=args.fault_429,
            fault_drop=args.fault_drop,
            fault_malformed=args.fault_malformed,
            fault_slow=args.fault_slow,
            slow_s=args.slow_s,
            log_path=args.log,
            workers=args.workers,
        )
    except SimVLMConfigError as exc:
        raise SystemExit(f"egoloc sim-vlm: {exc}") from exc

    async def serve() -> None:
        server = SimVLMServer(config)
        base_url = await server.start()
        print(base_url, flush=True)
        print(
            "simulated VLM: figures obtained with it describe the pipeline, not GPT-4o",
            flush=True,
        )
        try:
            await asyncio.Event().wait()
        finally:
            await server.stop()

    try:
        asyncio.run(serve())
    except KeyboardInterrupt:
        pass
    return 0
