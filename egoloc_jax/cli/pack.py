"""`egoloc pack CORPUS`: pack each clip's depth PNGs into one memory-mappable array.

Writes CLIP/packed/depth.npy (uint16 [T, H, W]) and CLIP/packed/index.json per clip, and
CORPUS/packed_index.json listing them (docs/format.md). Readers then take depth from the memory
map, with no PNG decode. Clips whose pack is still fresh are skipped unless --force; clips without
depth are skipped. Exit status 1 if any clip could not be packed.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "pack",
        help="pack depth PNGs into memory-mappable arrays for fast corpus runs",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("corpus", type=Path, help="a folder of clip folders (or one clip folder)")
    parser.add_argument("--force", action="store_true", help="repack clips whose pack is fresh")
    parser.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    parser.set_defaults(func=run)


class _FrameProgress:
    """Frames-per-second progress on stderr, at most every two seconds."""

    def __init__(self, total_clips: int, enabled: bool) -> None:
        self.total_clips, self.enabled = total_clips, enabled
        self.frames = 0
        self.clip = 0
        self.start = self.last = time.monotonic()
        self._lock = threading.Lock()

    def frame(self) -> None:
        with self._lock:
            self.frames += 1
            now = time.monotonic()
            if not self.enabled or now - self.last < 2.0:
                return
            self.last = now
        rate = self.frames / max(now - self.start, 1e-9)
        print(
            f"pack: clip {self.clip}/{self.total_clips}, {self.frames} frames, {rate:.0f} frames/s",
            file=sys.stderr,
            flush=True,
        )


def run(args: argparse.Namespace) -> int:
    from egoloc_jax.io.corpus import clip_dirs, iter_corpus, write_packed_index
    from egoloc_jax.io.pack import pack_clip
    from egoloc_jax.io.types import ClipFormatError

    try:
        total = len(clip_dirs(args.corpus))
    except ClipFormatError as exc:
        print(f"egoloc pack: {exc}", file=sys.stderr)
        return 2
    progress = _FrameProgress(total, enabled=not args.no_progress)
    indexes: dict[str, dict[str, Any]] = {}
    counts = {"packed": 0, "fresh": 0, "no-depth": 0, "failed": 0}
    for i, entry in enumerate(iter_corpus(args.corpus), start=1):
        progress.clip = i
        if entry.reader is None:
            counts["failed"] += 1
            print(f"FAIL {entry.name}: {entry.error}")
            continue
        try:
            status, index = pack_clip(entry.reader, force=args.force, on_frame=progress.frame)
        except Exception as exc:  # one bad clip must not stop the corpus
            counts["failed"] += 1
            kind = "" if isinstance(exc, ClipFormatError) else f"unexpected {type(exc).__name__}: "
            print(f"FAIL {entry.name}: {kind}{exc}")
            continue
        finally:
            entry.reader.close()
        counts[status] += 1
        if index is not None:
            indexes[entry.name] = index
        label = {"packed": "packed", "fresh": "fresh ", "no-depth": "skip  "}[status]
        detail = " (no depth)" if status == "no-depth" else ""
        print(f"{label} {entry.name}{detail}", flush=True)
    single_clip = clip_dirs(args.corpus) == [args.corpus]
    if indexes and not single_clip:  # one clip folder is not a corpus: no corpus index
        write_packed_index(args.corpus, indexes)
    print(
        f"{total} clip(s): {counts['packed']} packed, {counts['fresh']} already fresh, "
        f"{counts['no-depth']} without depth, {counts['failed']} failed"
    )
    return 1 if counts["failed"] else 0
