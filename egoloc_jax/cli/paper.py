"""`egoloc paper --out DIR`: the paper's table layouts on synthetic corpora, in one command.

Synthesizes the corpora when none is given (DeskTIL-like: --desktil-per-level clips at each of
the low, mid and high clutter levels; ManiTIL-like: --manitil-clips clips), runs every method
variant the requested tables need with the simulated VLM (one resumable run folder per variant
under DIR/runs/<dataset>/<variant>/; the motion stage is computed once per corpus and motion
setting and reused), scores each, and writes DIR/tables.md, DIR/tables.json and DIR/report.html.
Rerunning skips finished work. SIGTERM or Ctrl-C stops the command after the clip-trials in
flight (exit status 128 + the signal); the rerun resumes there. Variants the code cannot run yet
are listed as "not available".

Tables: 1 (main comparison, per dataset), 2 (SASS ablation), 3 (discriminator input), 4
(feedback), 5 (std over trials), efficiency (calls, tokens, cost, time), sweep (simulated-VLM
error scale). Tables 2, 3 and 5 are on EgoPAT3D-DT in the paper; here they are laid out on the
DeskTIL-like corpus. Figures from the simulated VLM measure the pipeline, not GPT-4o.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def _tables(text: str) -> tuple[str, ...]:
    from egoloc_jax.evaluation.tables import ALL_TABLES

    chosen = tuple(t.strip() for t in text.split(",") if t.strip())
    unknown = [t for t in chosen if t not in ALL_TABLES]
    if unknown or not chosen:
        raise argparse.ArgumentTypeError(
            f"--tables: unknown {unknown or text!r}; choose from {','.join(ALL_TABLES)}"
        )
    return chosen


def _scales(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"--sweep-scales: numbers, got {text!r}") from None
    if not values or any(v < 0 for v in values):
        raise argparse.ArgumentTypeError("--sweep-scales: one or more numbers >= 0")
    return values


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size: WxH, e.g. 424x240, got {text!r}") from None
    if w < 32 or h < 32:
        raise argparse.ArgumentTypeError(f"--size: at least 32x32, got {text!r}")
    return w, h


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "paper",
        help="run every method variant of the paper's tables on synthetic corpora; write the tables",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder (resumable)")
    parser.add_argument("--desktil", type=Path, default=None, help="a DeskTIL-like corpus to use")
    parser.add_argument("--manitil", type=Path, default=None, help="a ManiTIL-like corpus to use")
    parser.add_argument(
        "--desktil-per-level", type=int, default=50, help="synthesized clips per clutter level (50)"
    )
    parser.add_argument(
        "--manitil-clips", type=int, default=80, help="synthesized ManiTIL-like clips (80)"
    )
    parser.add_argument("--trials", type=int, default=5, help="trials per clip (default 5)")
    parser.add_argument(
        "--tables",
        type=_tables,
        default="1,2,3,4,5,efficiency,sweep",
        help="which tables: 1,2,3,4,5,efficiency,sweep (default: all)",
    )
    parser.add_argument(
        "--sim-error-scale",
        type=float,
        default=1.0,
        help="simulated VLM error scale of every table but the sweep (default 1; 0 = no injected error)",
    )
    parser.add_argument(
        "--sweep-scales",
        type=_scales,
        default="0,0.5,1,2",
        help="error scales of the sweep table (default 0,0.5,1,2)",
    )
    parser.add_argument("--seed", type=int, default=0, help="trial seed (default 0)")
    parser.add_argument("--synth-seed", type=int, default=1, help="corpus seed (default 1)")
    parser.add_argument(
        "--size", type=_size, default="424x240", help="synthesized frame size WxH (424x240)"
    )
    parser.add_argument("--workers", type=int, default=None, help="synthesis processes")
    parser.add_argument(
        "--save-prompts",
        action="store_true",
        help="keep the images sent to the VLM by the main variant (shown in the report)",
    )
    parser.add_argument("--no-report", action="store_true", help="skip DIR/report.html")
    parser.add_argument(
        "--report-max-clips", type=int, default=12, help="clips per dataset in the report (12)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import signal
    import sys

    from egoloc_jax.report.paper import PaperInterrupted, PaperOptions, run_paper

    tables = args.tables if isinstance(args.tables, tuple) else _tables(args.tables)
    scales = (
        args.sweep_scales if isinstance(args.sweep_scales, tuple) else _scales(args.sweep_scales)
    )
    for name in ("desktil_per_level", "manitil_clips", "trials"):
        if getattr(args, name) < 1:
            print(f"paper: --{name.replace('_', '-')} must be >= 1", file=sys.stderr)
            return 2
    if args.sim_error_scale < 0:
        print("paper: --sim-error-scale must be >= 0", file=sys.stderr)
        return 2
    for name in ("desktil", "manitil"):
        given = getattr(args, name)
        if given is not None and not given.is_dir():
            print(f"paper: --{name} {given}: not a folder", file=sys.stderr)
            return 2
    options = PaperOptions(
        out=args.out,
        desktil=args.desktil,
        manitil=args.manitil,
        desktil_per_level=args.desktil_per_level,
        manitil_clips=args.manitil_clips,
        trials=args.trials,
        tables=tables,
        sim_error_scale=args.sim_error_scale,
        sweep_scales=scales,
        seed=args.seed,
        synth_seed=args.synth_seed,
        size=args.size if isinstance(args.size, tuple) else _size(args.size),
        workers=args.workers,
        save_prompts=args.save_prompts,
        report=not args.no_report,
        report_max_clips=args.report_max_clips,
    )
    try:
        run_paper(options)
    except PaperInterrupted as stop:  # the shell's convention, as `egoloc run`: 128 + signal
        print(f"paper: {stop}", file=sys.stderr)
        return 128 + int(getattr(signal, stop.signal_name, signal.SIGTERM))
    return 0
