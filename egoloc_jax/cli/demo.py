"""`egoloc demo`: the main job on its embedded default.

Until the pipeline lands it builds a small synthetic corpus, validates it and prints its summary.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="run the main job on a small synthetic corpus (the embedded default)",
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
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    raise SystemExit("egoloc demo: the synthetic world is not built yet")
