"""Load test of the orchestrator against the simulated VLM: limits, faults, no loss, no repeats.

    python -m benchmarks.load_test                       # the full run: 5,000 requests at 600/min
    python -m benchmarks.load_test --requests 300 --rpm 6000   # a quick check (about a minute)

The simulated VLM runs in this process (a background thread) with an RPM limit and injected faults
(default 10% 5xx, 5% 429, 2% dropped connections, 1% malformed 200 bodies). The client runs as a
subprocess: the orchestrator at concurrency 256, its RPM limit set to the server's, its cache a
SQLite file in a temporary folder. Every request has a distinct content (its own small pictures and
a text nonce), so any repeated content hash in the server's log is a repeated request.

1. The client is started, and SIGKILLed once the server has answered `--kill-after` of the requests.
2. It is started again with the same cache and runs every request to its end.
3. Checks, from the second run's results and the server's request log (one line per request):
   - every request has exactly one result, and none failed;
   - no content hash was answered (200 with a valid body) more than once, and in particular no
     request answered and committed to the cache before the kill was sent again after it;
   - no 60 s window holds more than 2% over the limit in 200 answers (also reported: all
     arrivals per window, and the server's own limit refusals);
   - every answer the cache held at the kill was served from the cache on the restart.

Figures obtained with the simulated VLM measure the pipeline, not GPT-4o.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from egoloc_jax.simvlm import (
    BackgroundSimVLM,
    SimVLMConfig,
    content_hash,
    max_window_count,
    read_log,
)
from egoloc_jax.simvlm.scenes import compose_grid, compose_pair, draw_hand_scene

__all__ = ["main", "make_requests"]

MODEL = "gpt-4o"
KEY_ENV = "EGOLOC_LOADTEST_KEY"  # a placeholder value for the local simulated server only
PROMPT_ID = "loadtest"
PROMPT_VERSION = "1"


def _jpeg(rgb: np.ndarray) -> bytes:
    import cv2

    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 85]
    )
    if not ok:
        raise RuntimeError("OpenCV could not encode a JPEG")
    return buf.tobytes()


def make_requests(n: int, seed: int) -> list[Any]:
    """n distinct requests, a third per role, each with its own pictures and a text nonce."""
    from egoloc_jax.orchestrator import ImagePart, Role, VLMRequest, localizer_schema

    out = []
    for i in range(n):
        role = (Role.DISCRIMINATOR, Role.LOCALIZER, Role.CHECKER)[i % 3]
        scene_seed = seed * 1_000_003 + i

        def scene(gap: int, k: int = 0, s: int = scene_seed) -> np.ndarray:
            return draw_hand_scene(gap, width=64, height=48, seed=s * 7 + k, noise=3.0)

        nonce = f"Load-test request {seed}:{i}."
        schema = None
        if role is Role.DISCRIMINATOR:
            picture = compose_pair(scene(12 * (i % 2)), scene(12 * ((i // 2) % 2), 1), separator=2)
            texts = (
                "Target transition: contact or separation",
                "Layout: two crops side by side, left earlier, right later",
                nonce,
            )
        elif role is Role.LOCALIZER:
            gaps = [12, 6, 0, 0] if i % 2 else [0, 0, 6, 12]
            picture = compose_grid([scene(g, k) for k, g in enumerate(gaps)], 2, 2, gutter=2)
            target = "contact" if i % 2 else "separation"
            texts = (
                f"Target transition: {target}",
                "Layout: 2 x 2 grid, tiles numbered 1 to 4 in time order, row-major",
                nonce,
            )
            schema = localizer_schema(4)
        else:
            picture = scene(12 * (i % 2))
            target = "contact" if (i // 2) % 2 else "separation"
            texts = (f"Target transition: {target}", "Layout: one frame", nonce)
        out.append(
            VLMRequest(
                role=role,
                images=(ImagePart(_jpeg(picture), detail="high"),),
                system_text=f"You are the {role.value} of a hand-object contact study (load test).",
                user_texts=texts,
                prompt_id=PROMPT_ID,
                prompt_version=PROMPT_VERSION,
                schema=schema,
                clip_id=f"load-{i // 3}",
            )
        )
    return out


# -- the client (a subprocess, so that it can be killed) ------------------------------------


async def _worker(args: argparse.Namespace) -> int:
    from egoloc_jax.orchestrator import (
        Orchestrator,
        OrchestratorConfig,
        OrchestratorError,
        RetryPolicy,
        Timeouts,
    )

    requests = make_requests(args.requests, args.seed)
    config = OrchestratorConfig(
        base_url=args.base_url,
        model=MODEL,
        provider="openai",
        api_key_env=KEY_ENV,
        concurrency=args.concurrency,
        rpm=args.rpm,
        cache_path=args.cache,
        progress=False,
        seed=args.seed,
        timeouts=Timeouts(total=60.0, connect=10.0, sock_read=30.0),
        retry=RetryPolicy(max_attempts=12, max_delay=20.0),
    )
    started = time.monotonic()
    with open(args.results, "a", encoding="utf-8") as out:
        async with Orchestrator(config) as orch:

            async def one(i: int, request: Any) -> None:
                record: dict[str, Any] = {"i": i}
                try:
                    result = await orch.submit(request)
                    record.update(
                        key=result.cache_key,
                        cached=result.cached,
                        attempts=result.attempts,
                        answer=result.answer_dict(),
                        error=None,
                    )
                except OrchestratorError as exc:
                    record.update(
                        key=request.cache_key(MODEL), error=f"{type(exc).__name__}: {exc}"
                    )
                out.write(json.dumps(record) + "\n")
                out.flush()

            await asyncio.gather(*(one(i, r) for i, r in enumerate(requests)))
            summary = orch.summary()
    print(summary, file=sys.stderr)
    print(json.dumps({"seconds": time.monotonic() - started}))
    return 0


# -- the driver ------------------------------------------------------------------------------


def _spawn(
    args: argparse.Namespace, base_url: str, cache: Path, results: Path, log: Path
) -> subprocess.Popen:
    cmd = [
        sys.executable, "-m", "benchmarks.load_test", "--worker",
        "--base-url", base_url, "--cache", str(cache), "--results", str(results),
        "--requests", str(args.requests), "--rpm", str(args.rpm),
        "--concurrency", str(args.concurrency), "--seed", str(args.seed),
    ]  # fmt: skip
    env = {**os.environ, KEY_ENV: "simulated-server-placeholder"}
    return subprocess.Popen(cmd, env=env, stdout=log.open("a"), stderr=subprocess.STDOUT)


def _cache_keys(path: Path) -> set[str]:
    from egoloc_jax.orchestrator import SQLiteStore

    if not path.exists():
        return set()
    store = SQLiteStore(path)
    try:
        return set(store.keys())
    finally:
        store.close()


def _read_results(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    rows = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue  # a line torn by the kill
    return rows


def drive(args: argparse.Namespace) -> dict[str, Any]:
    from egoloc_jax.orchestrator import get_profile

    out_dir = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="egoloc-loadtest-"))
    out_dir.mkdir(parents=True, exist_ok=True)
    cache, server_log = out_dir / "cache.sqlite", out_dir / "server_log.jsonl"
    for p in (cache, server_log, out_dir / "results_1.jsonl", out_dir / "results_2.jsonl"):
        p.unlink(missing_ok=True)

    print(f"building {args.requests} distinct requests ...", flush=True)
    requests = make_requests(args.requests, args.seed)
    profile = get_profile("openai")
    key_of = [r.cache_key(MODEL) for r in requests]
    hash_of = [content_hash(r.chat_body(profile, MODEL)) for r in requests]
    index_of_hash = {h: i for i, h in enumerate(hash_of)}
    if len(set(hash_of)) != len(hash_of) or len(set(key_of)) != len(key_of):
        raise SystemExit("load test: generated requests are not all distinct")

    server_rpm = args.rpm if args.server_rpm is None else args.server_rpm
    config = SimVLMConfig(
        seed=args.seed,
        rpm=server_rpm,
        fault_5xx=args.fault_5xx,
        fault_429=args.fault_429,
        fault_drop=args.fault_drop,
        fault_malformed=args.fault_malformed,
        log_path=server_log,
    )
    report: dict[str, Any] = {
        "requests": args.requests,
        "rpm": args.rpm,
        "server_rpm": server_rpm,
        "concurrency": args.concurrency,
        "faults": {
            "5xx": args.fault_5xx,
            "429": args.fault_429,
            "drop": args.fault_drop,
            "malformed": args.fault_malformed,
        },
        "out": str(out_dir),
        "note": "simulated VLM: these figures measure the pipeline, not GPT-4o",
    }
    t0 = time.time()
    with BackgroundSimVLM(config) as sim:
        stats = sim.server.stats
        kill_time = None
        if args.kill_after > 0:
            target = int(args.kill_after * args.requests)
            print(f"run 1: killing the client after {target} answers", flush=True)
            proc = _spawn(
                args, sim.base_url, cache, out_dir / "results_1.jsonl", out_dir / "client_1.log"
            )
            while proc.poll() is None and len(stats.answered) < target:
                time.sleep(0.02)
            if proc.poll() is None:
                proc.send_signal(signal.SIGKILL)
                kill_time = time.time()
            proc.wait()
            report["killed"] = kill_time is not None
            cached_before = _cache_keys(cache)
            report["cached_at_kill"] = len(cached_before)
            # Requests the dead client had already written to its sockets are still being read
            # and answered (to nobody): wait until the server is idle, so that the restart begins
            # on a quiet server and these "ghosts" are told apart by time.
            quiet_since, seen = time.time(), stats.received
            deadline = time.time() + 60.0
            while time.time() - quiet_since < 1.0 and time.time() < deadline:
                time.sleep(0.05)
                if stats.received != seen:
                    quiet_since, seen = time.time(), stats.received

        print("run 2: the client runs every request to its end", flush=True)
        t_run2 = time.time()
        proc = _spawn(
            args, sim.base_url, cache, out_dir / "results_2.jsonl", out_dir / "client_2.log"
        )
        proc.wait()
        report["run2_seconds"] = round(time.time() - t_run2, 1)
        report["run2_exit"] = proc.returncode
    report["total_seconds"] = round(time.time() - t0, 1)

    # -- checks ----------------------------------------------------------------------------
    log = read_log(server_log)
    results = _read_results(out_dir / "results_2.jsonl")
    per_index = Counter(r["i"] for r in results)
    errors = [r for r in results if r.get("error")]
    report["results"] = len(results)
    report["missing"] = sum(1 for i in range(args.requests) if per_index[i] == 0)
    report["duplicated_results"] = sum(1 for c in per_index.values() if c > 1)
    report["failed"] = len(errors)
    report["failed_examples"] = [r["error"] for r in errors[:3]]
    report["wrong_keys"] = sum(1 for r in results if r.get("key") != key_of[r["i"]])

    answered = Counter(r["hash"] for r in log if r.get("answered"))
    report["server_received"] = len(log)
    report["server_answered"] = sum(answered.values())
    twice = {h for h, c in answered.items() if c > 1}
    report["answered_more_than_once"] = len(twice)
    report["unknown_hashes"] = sum(1 for h in answered if h not in index_of_hash)
    report["by_fault"] = dict(Counter(str(r.get("fault")) for r in log))

    inflight: set[str] = set()
    if kill_time is not None:
        cached_hashes = {hash_of[i] for i, k in enumerate(key_of) if k in cached_before}
        run2 = [r for r in log if r["t"] >= t_run2]
        after = Counter(r["hash"] for r in run2 if r.get("answered"))
        report["repeated_after_kill_though_cached"] = sum(1 for h in cached_hashes if after[h])
        # In flight at the kill: answered by the server but never committed by the client, either
        # before the kill or after it (requests already sent, read by the server after the kill).
        answered_run1 = {r["hash"] for r in log if r.get("answered") and r["t"] < t_run2}
        inflight = answered_run1 - cached_hashes
        report["answered_in_run1"] = len(answered_run1)
        report["in_flight_at_kill_answered_uncommitted"] = len(inflight)
        report["of_those_asked_again_in_run2"] = sum(1 for h in inflight if after[h])
        hits = sum(1 for r in results if r.get("cached"))
        report["run2_cache_hits"] = hits
        report["cached_at_kill_served_from_cache"] = sum(
            1 for r in results if r.get("cached") and r["key"] in cached_before
        )

    ok_times = [r["t_done"] for r in log if r.get("answered")]
    all_times = [r["t"] for r in log]
    limit = args.rpm
    report["max_200_in_60s"] = max_window_count(ok_times)
    report["max_arrivals_in_60s"] = max_window_count(all_times)
    # Attempts a provider would count: all but the refused ones (injected or genuine 429s).
    admitted = [r["t"] for r in log if r.get("fault") not in ("429", "ratelimit")]
    report["max_admitted_arrivals_in_60s"] = max_window_count(admitted)
    report["limit_refusals_429"] = sum(1 for r in log if r.get("fault") == "ratelimit")
    report["window_over_limit_pct"] = round(100.0 * (report["max_200_in_60s"] / limit - 1.0), 2)

    checks = {
        "every request has exactly one result": report["missing"] == 0
        and report["duplicated_results"] == 0
        and report["results"] == args.requests,
        "no request failed": report["failed"] == 0,
        "no content answered twice (beyond those in flight at the kill)": not (twice - inflight),
        "no 60 s window over the limit by more than 2%": report["max_200_in_60s"] <= 1.02 * limit,
    }
    if kill_time is not None:
        checks["no cached answer asked again after the kill"] = (
            report["repeated_after_kill_though_cached"] == 0
        )
        checks["in flight at the kill <= concurrency"] = len(inflight) <= args.concurrency
        checks["every answer cached at the kill served from the cache"] = report[
            "cached_at_kill_served_from_cache"
        ] == len(cached_before)
    report["checks"] = checks
    report["passed"] = all(checks.values())
    (out_dir / "report.json").write_text(json.dumps(report, indent=2))
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.load_test", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("--requests", type=int, default=5000)
    parser.add_argument("--rpm", type=int, default=600, help="the limit, client and server")
    parser.add_argument(
        "--server-rpm",
        type=int,
        default=None,
        help="server limit (default --rpm; 0 = none, to test the client's pacing alone)",
    )
    parser.add_argument("--concurrency", type=int, default=256)
    parser.add_argument(
        "--kill-after",
        type=float,
        default=0.5,
        help="fraction answered before SIGKILL (0 = no kill)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fault-5xx", type=float, default=0.10)
    parser.add_argument("--fault-429", type=float, default=0.05)
    parser.add_argument("--fault-drop", type=float, default=0.02)
    parser.add_argument("--fault-malformed", type=float, default=0.01)
    parser.add_argument("--out", default=None, help="folder for the cache, logs and report.json")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--base-url", help=argparse.SUPPRESS)
    parser.add_argument("--cache", help=argparse.SUPPRESS)
    parser.add_argument("--results", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return asyncio.run(_worker(args))
    report = drive(args)
    print(json.dumps(report, indent=2))
    return 0 if report["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
