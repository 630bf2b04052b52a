"""`egoloc validate CORPUS`: check every clip of a corpus against the clip format v1.

Prints one line per clip, `OK  name` or `FAIL name` followed by its problems indented as
`file: field: message` (files relative to the corpus), then a summary. Every frame is decoded.
Exit status: 0 when every clip is valid, 1 when any is not (or none was found), 2 when CORPUS is
not a folder. A bad clip never stops the run: unexpected errors are reported as its problems.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "validate",
        help="check every clip of a corpus against the clip format (exit 0 only if all valid)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("corpus", type=Path, help="a folder of clip folders (or one clip folder)")
    parser.add_argument(
        "--json",
        action="store_true",
        help="print JSON lines instead: one {clip, ok, problems} per clip, then {summary}",
    )
    parser.add_argument(
        "--max-problems",
        type=int,
        default=20,
        metavar="N",
        help="problems printed per clip in text mode (default: 20; --json prints all)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    parser.set_defaults(func=run)


class Progress:
    """Progress on stderr, at most every `every` seconds: silent on corpora that finish quickly."""

    def __init__(self, total: int, verb: str, *, enabled: bool, every: float = 2.0) -> None:
        self.total, self.verb, self.enabled, self.every = total, verb, enabled, every
        self.start = self.last = time.monotonic()

    def update(self, done: int, failed: int) -> None:
        now = time.monotonic()
        if not self.enabled or done >= self.total or now - self.last < self.every:
            return
        self.last = now
        rate = done / max(now - self.start, 1e-9)
        print(
            f"{self.verb}: {done}/{self.total} clips, {failed} failed, {rate:.1f} clips/s",
            file=sys.stderr,
            flush=True,
        )


def _problem_json(problem: Any) -> dict[str, Any]:
    return {"file": problem.file, "field": problem.field, "message": problem.message}


def run(args: argparse.Namespace) -> int:
    from egoloc_jax.io.corpus import clip_dirs
    from egoloc_jax.io.types import ClipFormatError
    from egoloc_jax.io.validate import relative_name, validate_clip

    try:
        dirs = clip_dirs(args.corpus)
    except ClipFormatError as exc:
        print(f"egoloc validate: {exc}", file=sys.stderr)
        return 2
    base = args.corpus.parent if dirs == [args.corpus] else args.corpus

    def check(path: Path) -> list[ClipFormatError]:
        try:
            return validate_clip(path, root=base)
        except Exception as exc:  # a bug or an OS error on one clip must not stop the corpus
            return [
                ClipFormatError(
                    relative_name(path, base), None, f"unexpected {type(exc).__name__}: {exc}"
                )
            ]

    progress = Progress(len(dirs), "validate", enabled=not args.no_progress)
    ok = failed = 0
    # Two clips in flight: one decodes while the other's results print. Each clip's frames are
    # decoded in the shared decode pool; this outer pool only overlaps clips.
    window: deque[tuple[Path, Future[list[ClipFormatError]]]] = deque()
    with ThreadPoolExecutor(max_workers=2, thread_name_prefix="egoloc-validate") as outer:
        pending = iter(dirs)
        for path in pending:
            window.append((path, outer.submit(check, path)))
            if len(window) < 2:
                continue
            ok, failed = _report(*window.popleft(), args, ok, failed)
            progress.update(ok + failed, failed)
        while window:
            ok, failed = _report(*window.popleft(), args, ok, failed)
            progress.update(ok + failed, failed)
    total = ok + failed
    if args.json:
        print(json.dumps({"summary": {"clips": total, "ok": ok, "failed": failed}}))
    elif total == 0:
        print(f"no clips found in {args.corpus}")
    else:
        print(f"{total} clip(s): {ok} ok, {failed} failed")
    return 0 if total and not failed else 1


def _report(
    path: Path, future: Future, args: argparse.Namespace, ok: int, failed: int
) -> tuple[int, int]:
    problems = future.result()
    if args.json:
        print(
            json.dumps(
                {
                    "clip": path.name,
                    "ok": not problems,
                    "problems": [_problem_json(p) for p in problems],
                }
            ),
            flush=True,
        )
    elif not problems:
        print(f"OK  {path.name}", flush=True)
    else:
        print(f"FAIL {path.name}")
        for problem in problems[: args.max_problems]:
            print(f"    {problem}")
        if len(problems) > args.max_problems:
            print(f"    ... and {len(problems) - args.max_problems} more (use --json for all)")
        sys.stdout.flush()
    return (ok + 1, failed) if not problems else (ok, failed + 1)
