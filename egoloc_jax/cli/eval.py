"""`egoloc eval OUT --gt CORPUS`: score a run's results against a corpus's annotations.

Prints the paper's Table 1 columns (mean over trials, ± the standard deviation over trials) and
writes every figure as JSON: `overall`, `overall_std` and `per_clip` hold SR@1, SR@3, SR@5, MAE,
MoF, IoU, miss_rate and extra_rate. The conventions for misses and extras are in
egoloc_jax/evaluation/metrics.py and the README.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "eval",
        help="score a run's results.jsonl against a corpus's annotations",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "out", type=Path, help="a run folder (holding results.jsonl) or a results file"
    )
    parser.add_argument("--gt", type=Path, required=True, help="the corpus with annotations.json")
    parser.add_argument(
        "--json", type=Path, default=None, help="write the figures here (default: OUT/eval.json)"
    )
    parser.add_argument(
        "--name", default=None, help="the row's name (default: from the run's manifest)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from egoloc_jax.evaluation.aggregate import score_results
    from egoloc_jax.evaluation.corpus_truth import load_truth
    from egoloc_jax.evaluation.tables import SIMULATED_VLM_NOTE, format_table
    from egoloc_jax.pipeline.results import read_results

    results_path = args.out / "results.jsonl" if args.out.is_dir() else args.out
    if not results_path.is_file():
        print(f"eval: {results_path}: no results file", file=sys.stderr)
        return 2
    manifest_path = results_path.parent / "run.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    truth = load_truth(args.gt)
    if not truth:
        print(f"eval: {args.gt}: no clip with annotations.json", file=sys.stderr)
        return 2
    score = score_results(read_results(results_path), truth)
    simulated = manifest.get("vlm", {}).get("kind") == "sim"
    name = args.name or manifest.get("method", {}).get("name", "EgoLoc")
    print(
        format_table(
            f"{score.clips} clips, {score.trials} trial(s), {score.failed} failed, {score.missing} missing",
            [(name, score.overall, score.overall_std)],
            note=SIMULATED_VLM_NOTE if simulated else None,
            with_std=score.trials > 1,
        )
    )
    payload = score.to_json() | {"simulated_vlm": simulated, "results": str(results_path)}
    target = args.json or results_path.parent / "eval.json"
    target.write_text(json.dumps(payload, indent=1))
    print(f"figures: {target}")
    return 0
