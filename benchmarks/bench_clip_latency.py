"""How long one clip waits for its answers: EgoLoc against T-PIVOT and GreedyVLM.

The paper (Sec. 4.2) says EgoLoc completes a TIL inference in 0.53x to 0.77x the time T-PIVOT
takes. That is latency, not cost: T-PIVOT's grids depend on one another (each halves the window
around the last answer, and the separation is searched after the contact), while EgoLoc's velocity
minima are independent and run concurrently, so a clip waits for its longest chain of calls.

This benchmark runs each method over the same clips, one clip at a time (nothing else in flight,
no rate limit, no cached answer: a fresh run folder per method), against the simulated VLM with a
latency drawn per request (log-normal, median --latency-ms), and reports per clip:

- calls: every VLM call the clip made (what it costs);
- chain: the longest run of calls that had to wait for one another (EgoLoc: the longest minimum's
  calls plus the doubled-event checks after pairing; T-PIVOT: all of its grids; GreedyVLM: one;
  egoloc_jax.evaluation.efficiency.longest_chain, the efficiency table's "calls in series");
- latency: the clip's wall time from its first call to its last answer.

Figures come from the simulated VLM: they measure the pipeline, not GPT-4o.

    python -m benchmarks.bench_clip_latency CORPUS [--clips 12] [--latency-ms 1500]
        [--out out/bench_clip_latency] [--motion-dir DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
from pathlib import Path
from typing import Any

from egoloc_jax.evaluation.efficiency import run_efficiency
from egoloc_jax.io.corpus import clip_dirs
from egoloc_jax.pipeline.config import MethodConfig
from egoloc_jax.pipeline.results import read_results
from egoloc_jax.pipeline.runner import RunOptions, VLMEndpoint, run_corpus

METHODS: tuple[MethodConfig, ...] = (
    MethodConfig(),
    MethodConfig(strategy="tpivot", n_adj=2),
    MethodConfig(strategy="tpivot", n_adj=3),
    MethodConfig(strategy="tpivot", n_adj=4),
    MethodConfig(strategy="greedy"),
)


def summarize(config: MethodConfig, results: Path) -> dict[str, Any]:
    records = read_results(results)
    ok = [record for record in records if record["status"] == "ok"]
    if not ok:
        raise RuntimeError(f"{results}: no clip finished ({len(records)} failed)")
    spent = run_efficiency(ok).overall  # one trial: the means over the clips
    return {
        "method": config.name,
        "clips": len(ok),
        "failed": len(records) - len(ok),
        "calls_per_clip": spent["calls"],
        "chain_per_clip": spent["chain_calls"],
        "latency_s_median": statistics.median(record["usage"]["wall_s"] for record in ok),
        "latency_s_mean": spent["wall_s"],
    }


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("corpus", type=Path)
    parser.add_argument("--clips", type=int, default=12, help="the first N clips (default 12)")
    parser.add_argument(
        "--latency-ms", type=float, default=1500.0, help="median simulated latency per request"
    )
    parser.add_argument("--out", type=Path, default=Path("out/bench_clip_latency"))
    parser.add_argument("--motion-dir", type=Path, default=None, help="reuse these motion records")
    args = parser.parse_args()
    if args.clips < 1:
        parser.error("--clips: expected at least 1")
    if args.latency_ms <= 0:
        parser.error("--latency-ms: expected a positive latency")
    clips = clip_dirs(args.corpus)[: args.clips]
    if not clips:
        print(f"bench_clip_latency: {args.corpus}: no clip folder", file=sys.stderr)
        return 2
    vlm = VLMEndpoint(kind="sim", sim_latency_ms=args.latency_ms)
    motion_dir = args.motion_dir
    rows = []
    for config in METHODS:
        out = args.out / config.name.replace(" ", "_").replace("(", "").replace(")", "")
        shutil.rmtree(out, ignore_errors=True)  # no cached answer: every call is timed
        options = RunOptions(
            trials=1,
            method=config,
            max_clips_in_flight=1,
            progress=False,
            motion_dir=motion_dir,
            handle_signals=False,
        )
        run_corpus(clips, out, vlm=vlm, options=options)
        motion_dir = motion_dir or out / "dynamics"  # the motion stage once, for every method
        rows.append(summarize(config, out / "results.jsonl"))
        print(f"  {config.name}: done", file=sys.stderr)

    reference = next(r for r in rows if r["method"] == "T-PIVOT (N_adj=2)")
    print(
        f"{len(clips)} clips, one at a time, simulated VLM latency median {args.latency_ms:g} ms "
        "(figures from the simulated VLM: they measure the pipeline, not GPT-4o)"
    )
    header = (
        "method               calls/clip  chain/clip  latency s/clip (median, mean)  vs T-PIVOT 2"
    )
    print(header)
    for row in rows:
        ratio = row["latency_s_mean"] / reference["latency_s_mean"]
        print(
            f"{row['method']:<20} {row['calls_per_clip']:10.1f}  {row['chain_per_clip']:10.1f}  "
            f"{row['latency_s_median']:14.2f} {row['latency_s_mean']:6.2f}            "
            f"{ratio:6.2f}x"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "latency.json").write_text(
        json.dumps(
            {
                "clips": len(clips),
                "latency_ms": args.latency_ms,
                "vlm": "simulated",
                "methods": rows,
            },
            indent=1,
        )
    )
    print(f"figures: {args.out / 'latency.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
