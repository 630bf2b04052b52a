"""The `egoloc` command line: one entry point, one module per subcommand.

Every module of this package whose name does not start with an underscore is a subcommand: it
exposes `add_parser(subparsers)`, which registers its parser and sets `func`. Heavy imports (JAX,
OpenCV) stay inside the subcommand's run function so that `--help` is instant.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

__all__ = ["build_parser", "main"]


def subcommand_modules() -> list[str]:
    """The subcommand modules, sorted by name (the order `egoloc --help` lists them)."""
    return sorted(
        f"{__name__}.{info.name}"
        for info in pkgutil.iter_modules(__path__)
        if not info.name.startswith("_")
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="egoloc",
        description="EgoLoc-JAX: find hand-object contact and separation frames in egocentric video.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module_name in subcommand_modules():
        importlib.import_module(module_name).add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from egoloc_jax.compile_cache import enable_compilation_cache

    enable_compilation_cache()
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
