"""A corpus is a folder of clip folders. This module walks one lazily and never raises on a bad clip.

Which folders are clips: every sub-folder with a meta.json, and every sub-folder without one that
still looks like a clip (rgb/, rgb.mp4 or depth/): that one is yielded as an invalid entry, so a
clip that lost its meta.json is reported rather than silently skipped. A folder that is itself a
clip (by the same rule) is treated as a corpus of that one clip.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from egoloc_jax.io import pack
from egoloc_jax.io.reader import ClipReader, open_clip
from egoloc_jax.io.types import ClipFormatError
from egoloc_jax.io.writer import write_json_atomic

__all__ = [
    "PACKED_INDEX_FILE",
    "PACKED_INDEX_FORMAT",
    "CorpusEntry",
    "clip_dirs",
    "iter_corpus",
    "write_packed_index",
]

PACKED_INDEX_FILE = "packed_index.json"
PACKED_INDEX_FORMAT = "egoloc-packed-index/1"
_CLIP_MARKERS = ("meta.json", "rgb", "rgb.mp4", "depth")


@dataclass(frozen=True)
class CorpusEntry:
    """One clip of a corpus: a reader when it opened, else the error that stopped it."""

    name: str
    path: Path
    reader: ClipReader | None = None
    error: Exception | None = None

    @property
    def ok(self) -> bool:
        return self.reader is not None


def _looks_like_clip(path: Path) -> bool:
    return any((path / marker).exists() for marker in _CLIP_MARKERS)


def clip_dirs(corpus: str | os.PathLike[str]) -> list[Path]:
    """The clip folders of `corpus`, sorted by name (see the module docstring for the rule).

    Raises ClipFormatError when `corpus` is not a folder: that is a bad corpus, not a bad clip.
    """
    root = Path(corpus)
    if not root.is_dir():
        raise ClipFormatError(str(root), None, "not a corpus folder")
    if _looks_like_clip(root):  # a clip, perhaps one that lost its meta.json
        return [root]
    with os.scandir(root) as it:
        names = sorted(e.name for e in it if not e.name.startswith(".") and e.is_dir())
    return [root / name for name in names if _looks_like_clip(root / name)]


def iter_corpus(
    corpus: str | os.PathLike[str], *, pool: Executor | None = None
) -> Iterator[CorpusEntry]:
    """Yield one entry per clip folder of `corpus`, sorted by name, opening each only when reached.

    Errors name files relative to the corpus folder. Opening never raises: a clip that cannot be
    opened, for any reason, comes back with `error` set.
    """
    root = Path(corpus)
    dirs = clip_dirs(root)
    base = root.parent if dirs == [root] else root
    for path in dirs:
        try:
            reader = open_clip(path, root=base, pool=pool)
        except Exception as exc:  # a bad clip must not stop the corpus
            yield CorpusEntry(path.name, path, error=exc)
        else:
            yield CorpusEntry(path.name, path, reader=reader)


def write_packed_index(corpus: str | os.PathLike[str], entries: dict[str, dict[str, Any]]) -> Path:
    """Write CORPUS/packed_index.json: each packed clip's per-clip index, with its file relative
    to the corpus. Informative (for tools that want one listing); readers use the per-clip index."""
    root = Path(corpus)
    clips = {
        name: {**index, "file": f"{name}/{pack.PACK_DIR}/{index['file']}"}
        for name, index in sorted(entries.items())
    }
    target = root / PACKED_INDEX_FILE
    write_json_atomic(target, {"format": PACKED_INDEX_FORMAT, "clips": clips})
    return target
