"""The packed depth of a clip: one memory-mappable uint16 array instead of T PNG files.

Layout (docs/format.md): `CLIP/packed/depth.npy` holds the raw uint16 depth [T, H, W], and
`CLIP/packed/index.json` says what it is and which PNGs it came from. The index carries a
fingerprint of the depth PNGs (names, sizes, modification times): when the PNGs change, the pack
is stale and readers ignore it, with a warning, rather than serve old depth.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from egoloc_jax.io.types import ClipFormatError, ClipMeta, is_finite_number
from egoloc_jax.io.video import map_in_pool
from egoloc_jax.io.writer import write_json_atomic

if TYPE_CHECKING:
    from egoloc_jax.io.reader import ClipReader

__all__ = [
    "DEPTH_FILE",
    "INDEX_FILE",
    "PACK_DIR",
    "PACK_FORMAT",
    "PackedDepthState",
    "depth_fingerprint",
    "pack_clip",
    "packed_depth_state",
]

PACK_DIR = "packed"
DEPTH_FILE = "depth.npy"
INDEX_FILE = "index.json"
PACK_FORMAT = "egoloc-packed-depth/1"


def depth_fingerprint(clip_dir: Path) -> str:
    """A digest of the names, sizes and modification times of `clip_dir/depth/*.png`.

    Stat-only, so that checking freshness costs one directory scan, not a decode. Copying a
    corpus without preserving times makes its packs stale: safe, and `egoloc pack` redoes them.
    """
    digest = hashlib.sha256()
    entries = []
    with os.scandir(clip_dir / "depth") as it:
        for entry in it:
            if entry.name.endswith(".png") and entry.is_file():
                st = entry.stat()
                entries.append((entry.name, st.st_size, st.st_mtime_ns))
    for name, size, mtime in sorted(entries):
        digest.update(f"{name}\0{size}\0{mtime}\n".encode())
    return digest.hexdigest()


@dataclass(frozen=True)
class PackedDepthState:
    """What `CLIP/packed/` holds for a clip.

    status: "absent" (no pack), "fresh" (usable; `array` is the read-only memory map), "stale"
    (the PNGs changed since packing) or "broken" (an index or array that does not match).
    """

    status: Literal["absent", "fresh", "stale", "broken"]
    file: str
    reason: str = ""
    array: np.ndarray | None = None
    index: dict[str, Any] | None = None


def _read_index(path: Path) -> dict[str, Any]:
    # Imported here: validate imports this module, and its strict JSON is what we want.
    from egoloc_jax.io.validate import load_json_strict

    obj = load_json_strict(path, str(path))
    if not isinstance(obj, dict):
        raise ValueError("index is not a JSON object")
    return obj


def packed_depth_state(clip_dir: Path, meta: ClipMeta, *, rel: str) -> PackedDepthState:
    """Look at `clip_dir/packed/` and say whether its depth can stand in for the PNGs.

    `rel` is the clip's name relative to its corpus, used to name files in messages.
    """
    pack_dir = clip_dir / PACK_DIR
    index_path = pack_dir / INDEX_FILE
    file = f"{rel}/{PACK_DIR}/{DEPTH_FILE}"
    if not index_path.exists():
        return PackedDepthState("absent", file)
    try:
        index = _read_index(index_path)
    except (ClipFormatError, ValueError) as exc:
        return PackedDepthState("broken", f"{rel}/{PACK_DIR}/{INDEX_FILE}", str(exc))
    expected_shape = [meta.num_frames, meta.height, meta.width]
    unit = index.get("depth_unit_m")
    if index.get("format") != PACK_FORMAT:
        return PackedDepthState("broken", file, f"index format {index.get('format')!r} unknown")
    if index.get("shape") != expected_shape or index.get("dtype") != "uint16":
        return PackedDepthState(
            "stale",
            file,
            f"index says {index.get('dtype')} {index.get('shape')}, meta.json needs uint16 "
            f"{expected_shape}",
        )
    if not is_finite_number(unit) or unit != meta.depth_unit_m:
        return PackedDepthState(
            "stale", file, f"packed with depth_unit_m={unit}, meta.json says {meta.depth_unit_m}"
        )
    try:
        fingerprint = depth_fingerprint(clip_dir)
    except OSError as exc:
        return PackedDepthState("stale", file, f"cannot scan depth/: {exc}")
    if index.get("fingerprint") != fingerprint:
        return PackedDepthState("stale", file, "the depth PNGs changed since it was packed")
    if index.get("file") != DEPTH_FILE:
        # Only our own file name: an index must not point a reader anywhere else on disk.
        return PackedDepthState(
            "broken", file, f"index file {index.get('file')!r} is not {DEPTH_FILE!r}"
        )
    try:
        array = np.load(pack_dir / DEPTH_FILE, mmap_mode="r")
    except (OSError, ValueError) as exc:
        return PackedDepthState("broken", file, f"cannot map the array: {exc}")
    if list(array.shape) != expected_shape or array.dtype != np.uint16:
        return PackedDepthState(
            "broken",
            file,
            f"array is {array.dtype} {list(array.shape)}, index says uint16 {expected_shape}",
        )
    return PackedDepthState("fresh", file, array=array, index=index)


def _fill(
    tmp: Path,
    reader: ClipReader,
    shape: tuple[int, int, int],
    pool: Executor | None,
    on_frame: Callable[[], None] | None,
) -> None:
    # The memory map lives only inside this call, so it is closed before the rename.
    out = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint16, shape=shape)

    def one(t: int) -> None:
        out[t] = reader.depth_png_raw(t)
        if on_frame is not None:
            on_frame()

    map_in_pool(one, range(shape[0]), pool)
    out.flush()


def pack_clip(
    reader: ClipReader,
    *,
    force: bool = False,
    pool: Executor | None = None,
    on_frame: Callable[[], None] | None = None,
) -> tuple[Literal["packed", "fresh", "no-depth"], dict[str, Any] | None]:
    """Pack `reader`'s depth PNGs into `CLIP/packed/`; return what happened and the index.

    A fresh pack is kept unless `force`. Writing is atomic: the old index goes first, the array
    is written under a temporary name and renamed, and the new index is written last, so a
    crash leaves either no pack or a complete one. The fingerprint is taken before decoding, so
    PNGs that change while we pack leave the pack stale, never wrong.
    """
    if not reader.has_depth:
        return "no-depth", None
    meta = reader.meta
    if not force:
        state = packed_depth_state(reader.path, meta, rel=reader.rel)
        if state.status == "fresh":
            return "fresh", state.index
    pack_dir = reader.path / PACK_DIR
    pack_dir.mkdir(exist_ok=True)
    index_path = pack_dir / INDEX_FILE
    index_path.unlink(missing_ok=True)
    fingerprint = depth_fingerprint(reader.path)
    shape = (meta.num_frames, meta.height, meta.width)
    tmp = pack_dir / (DEPTH_FILE + ".tmp")
    try:
        _fill(tmp, reader, shape, pool, on_frame)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, pack_dir / DEPTH_FILE)
    index = {
        "format": PACK_FORMAT,
        "file": DEPTH_FILE,
        "shape": list(shape),
        "dtype": "uint16",
        "depth_unit_m": meta.depth_unit_m,
        "fingerprint": fingerprint,
    }
    write_json_atomic(index_path, index)
    return "packed", index
