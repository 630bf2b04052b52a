"""`egoloc synth OUT`: write a synthetic RGB-D corpus with exact ground truth.

Each clip is a clip folder (format v1) named {preset}_{index:05d} with annotations.json,
hands.json and a gt/ folder (poses, 3D wrist, in-contact flags, touched object, instance masks,
objects.json, info.json). The same seed gives the same bytes whatever --workers is.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 424x240, got {text!r}") from None
    if w < 32 or h < 32:
        raise argparse.ArgumentTypeError(f"size must be at least 32x32, got {text!r}")
    return w, h


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "synth",
        help="write a synthetic egocentric RGB-D corpus with exact ground truth",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("out", type=Path, help="corpus folder to write (created)")
    parser.add_argument(
        "--preset",
        choices=("desktil", "manitil"),
        default="desktil",
        help="desktil: 1 interaction, ~6 s at 5 fps; manitil: 2-6 interactions, "
        "30 fps, 10-40 s (default: desktil)",
    )
    parser.add_argument("--clips", type=int, default=10, help="number of clips (default: 10)")
    parser.add_argument("--seed", type=int, default=0, help="corpus seed (default: 0)")
    parser.add_argument(
        "--clutter",
        choices=("low", "mid", "high", "mixed"),
        default="mixed",
        help="distractor level; mixed cycles low, mid, high (default: mixed)",
    )
    parser.add_argument(
        "--size",
        type=_size,
        default=(424, 240),
        help="frame size WxH, e.g. 424x240 or 640x480 (default: 424x240)",
    )
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    parser.add_argument(
        "--hand-noise",
        type=float,
        default=0.0,
        metavar="PX",
        help="Gaussian pixel noise on hands.json points (default: 0)",
    )
    parser.add_argument(
        "--motion-blur", action="store_true", help="average sub-frame renders over the exposure"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from egoloc_jax.synth import write_corpus

    if args.clips < 0:
        print("egoloc synth: --clips must be >= 0", file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print("egoloc synth: --workers must be >= 1", file=sys.stderr)
        return 2
    if args.hand_noise < 0:
        print("egoloc synth: --hand-noise must be >= 0", file=sys.stderr)
        return 2
    folders = write_corpus(
        args.out,
        preset=args.preset,
        clips=args.clips,
        seed=args.seed,
        clutter=args.clutter,
        size=args.size,
        workers=args.workers,
        progress=not args.quiet,
        hand_noise_px=args.hand_noise,
        motion_blur=args.motion_blur,
    )
    print(f"wrote {len(folders)} {args.preset} clips to {args.out}")
    return 0
