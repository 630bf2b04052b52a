"""`egoloc run CORPUS --out OUT`: EgoLoc over a corpus, with the simulated VLM or a real endpoint.

One line per clip and trial goes to OUT/results.jsonl as each finishes; rerunning the same command
resumes where it stopped (finished clips are skipped, and every VLM answer already received is
served from OUT/vlm_cache.sqlite, never paid twice). A failing clip is recorded with its reason.

Examples:
  egoloc run corpus --out out/run --vlm sim
  egoloc run corpus --out out/tpivot3 --strategy tpivot --n-adj 3     # a baseline (docs/baselines.md)
  OPENAI_API_KEY=... egoloc run corpus --out out/run --vlm-url https://api.openai.com/v1 \\
      --model gpt-4o --rpm 500 --tpm 30000 --budget-usd 20
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from egoloc_jax.cli._motion_args import add_motion_arguments, motion_fields


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run",
        help="localize contact and separation over a corpus (results.jsonl, resumable)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("corpus", type=Path, help="a corpus folder (or one clip folder)")
    parser.add_argument(
        "--out", type=Path, required=True, help="the run folder (created; reused to resume)"
    )
    vlm = parser.add_mutually_exclusive_group()
    vlm.add_argument(
        "--vlm",
        choices=["sim"],
        default=None,
        help="serve the simulated VLM on 127.0.0.1 (default when no --vlm-url)",
    )
    vlm.add_argument(
        "--vlm-url",
        default=None,
        help="an OpenAI-compatible base URL, e.g. https://api.openai.com/v1",
    )
    parser.add_argument(
        "--model",
        default="gpt-4o",
        help="model name (default: gpt-4o; also prices the simulated run)",
    )
    parser.add_argument(
        "--provider",
        default="openai",
        choices=["openai", "azure", "gemini-openai", "vllm", "ollama", "local"],
        help="endpoint profile (default: openai)",
    )
    parser.add_argument(
        "--api-key-env",
        default=None,
        help="environment variable holding the key (default: the provider's)",
    )
    parser.add_argument(
        "--n-adj", type=int, default=2, help="grid is N_ADJ x N_ADJ frames (paper: 2; default 2)"
    )
    parser.add_argument(
        "--trials", type=int, default=5, help="trials per clip (paper: 5; default 5)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the anchor sampling (default 0)"
    )
    parser.add_argument(
        "--feedback",
        choices=["none", "check", "check+icl"],
        default="check+icl",
        help="closed-loop feedback (default: check+icl, the paper's)",
    )
    parser.add_argument(
        "--sampling",
        choices=["3d", "2d"],
        default="3d",
        help="hand dynamics in 3D (default) or the image plane (SASS-2D)",
    )
    parser.add_argument(
        "--strategy",
        choices=["egoloc", "tpivot", "greedy", "threshold"],
        default="egoloc",
        help="the method: EgoLoc (default) or a baseline: T-PIVOT (grid N_ADJ x N_ADJ, 2..4), "
        "GreedyVLM, Threshold (no VLM); see docs/baselines.md",
    )
    parser.add_argument(
        "--anchors",
        choices=["sass", "random"],
        default="sass",
        help="EgoLoc's anchor pools: the self-adaptive sampling (default) or random (w/o SASS)",
    )
    parser.add_argument(
        "--disc-view",
        choices=["boundary", "anchor", "grid"],
        default="boundary",
        help="what the discriminator sees: hand crops of the window's boundary frames (default, "
        "the paper's), the anchor frame alone, or the whole grid",
    )
    parser.add_argument(
        "--n-ac",
        type=int,
        default=5,
        help="anchor candidates per speed minimum, and so the most resamples (default 5)",
    )
    parser.add_argument(
        "--window-stride-s",
        type=float,
        default=0.0,
        help="seconds between the grid's frames; 0 (default, the paper's): consecutive frames. "
        "0.1-0.2 suits 30 fps clips (docs/manitil_notes.md)",
    )
    parser.add_argument(
        "--unpaired",
        choices=["drop", "keep"],
        default="drop",
        help="a doubled event (a second contact while in contact): left out (default) or kept "
        "among the reported transitions, out of the in-contact segments only",
    )
    parser.add_argument(
        "--doubled",
        choices=["check", "order"],
        default="check",
        help="which transition of a doubled event stands: ask the checker about the frame midway "
        "(default) or by order (the checker-confirmed one, else the earlier)",
    )
    parser.add_argument("--rpm", type=float, default=None, help="requests per minute limit")
    parser.add_argument("--tpm", type=float, default=None, help="tokens per minute limit")
    parser.add_argument(
        "--concurrency", type=int, default=64, help="concurrent VLM requests (default 64)"
    )
    parser.add_argument(
        "--budget-usd", type=float, default=None, help="stop new work once this much is spent"
    )
    parser.add_argument(
        "--replay",
        action="store_true",
        help="serve every answer from the run's cache; a miss is an error",
    )
    parser.add_argument(
        "--save-prompts",
        action="store_true",
        help="write every image and text sent to OUT/prompts/",
    )
    parser.add_argument(
        "--sim-error-scale",
        type=float,
        default=1.0,
        help="simulated VLM: scale of its error rates (0 = no injected error; its 2D perception still errs)",
    )
    parser.add_argument("--sim-seed", type=int, default=0, help="simulated VLM: seed of its errors")
    parser.add_argument(
        "--sim-latency-ms", type=float, default=0.0, help="simulated VLM: median latency"
    )
    parser.add_argument(
        "--sim-log",
        type=Path,
        default=None,
        help="simulated VLM: JSONL log of every request it received",
    )
    parser.add_argument(
        "--motion-dir",
        type=Path,
        default=None,
        help="reuse the motion records in this folder (`egoloc dynamics --out DIR`, or another "
        "run's OUT/dynamics) when made with the same motion options",
    )
    add_motion_arguments(parser)
    parser.add_argument("--no-progress", action="store_true", help="no live progress line")
    parser.set_defaults(func=run)


def endpoint_from_args(args: argparse.Namespace):
    from egoloc_jax.pipeline.runner import VLMEndpoint

    if args.vlm_url:
        return VLMEndpoint(
            kind="endpoint",
            base_url=args.vlm_url,
            model=args.model,
            provider=args.provider,
            api_key_env=args.api_key_env,
        )
    return VLMEndpoint(
        kind="sim",
        model=args.model,
        sim_error_scale=args.sim_error_scale,
        sim_seed=args.sim_seed,
        sim_latency_ms=args.sim_latency_ms,
        sim_log=args.sim_log,
    )


def run(args: argparse.Namespace) -> int:
    from egoloc_jax.motion.stage import MotionOptions
    from egoloc_jax.pipeline.config import MethodConfig
    from egoloc_jax.pipeline.runner import RunOptions, run_corpus

    if not args.corpus.is_dir():
        print(f"run: {args.corpus}: not a folder", file=sys.stderr)
        return 2
    vlm = endpoint_from_args(args)
    try:
        method = MethodConfig(
            n_adj=args.n_adj,
            feedback=args.feedback,
            sampling=args.sampling,
            strategy=args.strategy,
            anchors=args.anchors,
            disc_view=args.disc_view,
            n_ac=args.n_ac,
            window_stride_s=args.window_stride_s,
            unpaired=args.unpaired,
            doubled=args.doubled,
        )
        motion = MotionOptions(
            n_adj=method.n_adj,
            n_ac=method.n_ac,
            force_2d=method.sampling == "2d",
            **motion_fields(args),
        )
    except ValueError as exc:
        print(f"run: {exc}", file=sys.stderr)
        return 2
    options = RunOptions(
        trials=args.trials,
        seed=args.seed,
        method=method,
        concurrency=args.concurrency,
        rpm=args.rpm,
        tpm=args.tpm,
        budget_usd=args.budget_usd,
        replay=args.replay,
        save_prompts=args.save_prompts,
        progress=False if args.no_progress else None,
        motion_dir=args.motion_dir,
        motion=motion,
    )
    summary = run_corpus(args.corpus, args.out, vlm=vlm, options=options)
    print(summary.describe(simulated=vlm.kind == "sim"))
    print(f"results: {args.out / 'results.jsonl'}")
    if summary.interrupted:  # the shell's convention: 128 + the signal's number
        return 128 + int(getattr(signal, summary.interrupted, signal.SIGTERM))
    return 0 if summary.failed == 0 else 1
