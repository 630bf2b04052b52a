"""`egoloc sheets OUT`: contact sheets of synthetic desktil clips, one per clutter level.

Writes sheet_low.png, sheet_mid.png and sheet_high.png: grids of frames of one clip each,
spanning reach, contact, carry and release, every tile labelled with its frame index and the
true in-contact state. For looking at what the renderer draws.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sheets",
        help="write contact sheets of synthetic clips (one per clutter level)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("out", type=Path, help="folder for the PNG sheets (created)")
    parser.add_argument("--seed", type=int, default=0, help="corpus seed (default: 0)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from egoloc_jax.synth import write_contact_sheets

    for path in write_contact_sheets(args.out, seed=args.seed):
        print(path)
    return 0
