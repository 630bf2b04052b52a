"""`egoloc dynamics CORPUS --out DIR`: the motion stage alone (hand motion and hand dynamics).

Writes DIR/<clip>.npz with wrist_cam [T,3], wrist_global [T,3], poses [T,4,4], speed [T],
speed_smooth [T], minima (frame times), candidates [M,N_ac], weights [M,N_ac], mode ("3d" or
"2d") and status; and DIR/summary.json. Frames are indexed from 0; poses[t] maps frame t's camera
coordinates into frame 0's. --report adds accuracy against gt/ where it exists (evaluation only);
--plots draws each clip's speed curve with its minima, candidates and true events.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from egoloc_jax.cli._motion_args import add_motion_arguments, motion_fields


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "dynamics",
        help="hand motion and dynamics of a corpus: poses, wrist trajectory, speed, anchor candidates",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("corpus", type=Path, help="a corpus folder (or one clip folder)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--report", action="store_true", help="accuracy against gt/ (synthetic corpora)"
    )
    parser.add_argument("--plots", action="store_true", help="write DIR/plots/<clip>.png")
    parser.add_argument(
        "--n-adj", type=int, default=2, help="grid size for uniform candidates (default 2)"
    )
    parser.add_argument(
        "--n-ac", type=int, default=5, help="anchor candidates per minimum (default 5)"
    )
    parser.add_argument(
        "--force-2d", action="store_true", help="image-plane dynamics even with depth"
    )
    add_motion_arguments(parser)
    parser.add_argument(
        "--frame-budget", type=int, default=512, help="padded frames per batch (default 512)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress line")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from egoloc_jax.io.corpus import clip_dirs, iter_corpus
    from egoloc_jax.motion.report import clip_accuracy, summarize_accuracy
    from egoloc_jax.motion.reuse import write_motion_options
    from egoloc_jax.motion.stage import MotionOptions, StageTimings, run_motion

    if not args.corpus.is_dir():
        print(f"dynamics: {args.corpus}: not a folder", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    dirs = {p.name: p for p in clip_dirs(args.corpus)}
    try:
        options = MotionOptions(
            n_adj=args.n_adj,
            n_ac=args.n_ac,
            force_2d=args.force_2d,
            frame_budget=args.frame_budget,
            **motion_fields(args),
        )
    except ValueError as exc:
        print(f"dynamics: {exc}", file=sys.stderr)
        return 2
    write_motion_options(args.out, options)  # lets `egoloc run --motion-dir` reuse the records
    timings = StageTimings()
    started = time.perf_counter()
    statuses: dict[str, dict] = {}
    accuracy: dict[str, dict] = {}
    show = not args.no_progress and sys.stderr.isatty()
    for record in run_motion(iter_corpus(args.corpus), options, timings=timings):
        statuses[record.name] = {
            "status": record.status,
            "error": record.error,
            "mode": record.mode,
        }
        if record.status == "ok":
            record.save(args.out / f"{record.name}.npz")
            if args.report:
                figures = clip_accuracy(record, dirs[record.name])
                if figures is not None:
                    accuracy[record.name] = figures
            if args.plots:
                from egoloc_jax.motion.plots import plot_speed

                (args.out / "plots").mkdir(exist_ok=True)
                plot_speed(record, args.out / "plots" / f"{record.name}.png", dirs[record.name])
        else:
            print(f"dynamics: {record.name}: FAILED: {record.error}", file=sys.stderr)
        if show:
            print(
                f"\rdynamics: {len(statuses)}/{len(dirs)} clips",
                end="",
                file=sys.stderr,
                flush=True,
            )
    if show:
        print(file=sys.stderr)
    wall = time.perf_counter() - started
    ok = sum(s["status"] == "ok" for s in statuses.values())
    summary = {
        "clips": len(statuses),
        "ok": ok,
        "failed": len(statuses) - ok,
        "modes": {m: sum(s["mode"] == m for s in statuses.values()) for m in ("3d", "2d")},
        "wall_s": wall,
        "timings": vars(timings),
        "clips_per_s_steady": (timings.clips / wall) if wall else None,
        "per_clip": statuses,
    }
    if args.report:
        summary["accuracy"] = summarize_accuracy(accuracy)
        summary["accuracy_per_clip"] = accuracy
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(
        f"dynamics: {ok}/{len(statuses)} clips ok in {wall:.1f} s "
        f"(decode {timings.decode_s:.1f} s, compile {timings.compile_s:.1f} s over "
        f"{timings.compiles} shapes, compute {timings.compute_s:.1f} s)"
    )
    if args.report:
        print("accuracy:", json.dumps(summary["accuracy"], indent=1))
    print(f"records: {args.out}")
    return 0 if ok == len(statuses) else 1
