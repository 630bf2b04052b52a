"""`egoloc demo`: the main job on its embedded default.

Builds a small synthetic DeskTIL-like corpus (all three clutter levels), serves the simulated VLM
on 127.0.0.1, runs EgoLoc over the corpus (motion stage, then discriminator, localizer, checker
and feedback), evaluates the results against the synthetic ground truth and prints the table.
A second `egoloc demo` with the same options reuses the corpus and resumes the run: nothing is
recomputed or re-asked. Figures come from the simulated VLM: they measure the pipeline, not GPT-4o.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="run the main job on a small synthetic corpus with the simulated VLM (the embedded default)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--out", type=Path, default=Path("out/demo"), help="output folder (default: out/demo)"
    )
    parser.add_argument(
        "--clips", type=int, default=6, help="synthetic clips to build (default: 6)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the synthetic corpus (default: 0)"
    )
    parser.add_argument(
        "--trials", type=int, default=2, help="trials per clip (default: 2; the paper uses 5)"
    )
    parser.add_argument(
        "--sim-error-scale",
        type=float,
        default=1.0,
        help="simulated VLM error scale (default 1; 0 = no injected error, only its 2D perception errs)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from egoloc_jax.cli import main as egoloc

    corpus = args.out / "corpus"
    run_dir = args.out / "run"
    if not (corpus.is_dir() and any(corpus.iterdir())):
        print(
            f"demo: 1/4 building {args.clips} synthetic DeskTIL-like clips in {corpus}",
            file=sys.stderr,
        )
        code = egoloc(["synth", str(corpus), "--preset", "desktil", "--clips", str(args.clips),
                       "--seed", str(args.seed), "--clutter", "mixed"])  # fmt: skip
        if code:
            return code
    else:
        print(f"demo: 1/4 reusing the corpus in {corpus}", file=sys.stderr)
    print("demo: 2/4 validating it", file=sys.stderr)
    code = egoloc(["validate", str(corpus), "--no-progress"])
    if code:
        return code
    print("demo: 3/4 running EgoLoc with the simulated VLM on 127.0.0.1", file=sys.stderr)
    code = egoloc(["run", str(corpus), "--out", str(run_dir), "--vlm", "sim", "--trials", str(args.trials),
                   "--sim-error-scale", str(args.sim_error_scale), "--save-prompts"])  # fmt: skip
    if code not in (0, 1):
        return code
    print("demo: 4/4 evaluating against the synthetic ground truth", file=sys.stderr)
    code = egoloc(["eval", str(run_dir), "--gt", str(corpus)])
    print(
        f"\noutputs:\n  corpus        {corpus}\n  results       {run_dir / 'results.jsonl'}\n"
        f"  figures       {run_dir / 'eval.json'}\n  VLM prompts   {run_dir / 'prompts'}\n"
        f"  motion stage  {run_dir / 'dynamics'}"
    )
    return code
