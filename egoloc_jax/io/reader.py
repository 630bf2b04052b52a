"""Reads one clip of format v1, lazily, decoding frames in a thread pool.

`open_clip` checks meta.json and the frame listing (cheap: one directory scan), so a clip that
opens has every frame file in place; frames are decoded, and checked, only when asked for. When a
fresh packed depth exists (egoloc_jax.io.pack) depth comes from its memory map, with no PNG
decode. `annotations.json` and `gt/` are ground truth: only `read_annotations`, which evaluation
calls, opens the former, and nothing here opens the latter.
"""

from __future__ import annotations

import os
import threading
import warnings
from collections.abc import Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Literal

import numpy as np

from egoloc_jax.io import pack
from egoloc_jax.io.types import Annotations, Clip, ClipFormatError, ClipMeta, HandFrame
from egoloc_jax.io.validate import (
    DEPTH_EXTS,
    RGB_EXTS,
    check_annotations,
    check_hands,
    check_meta,
    list_frames,
    load_json_strict,
    relative_name,
)
from egoloc_jax.io.video import VideoFrames, decode_depth_bytes, decode_rgb_bytes, map_in_pool

__all__ = ["ClipReader", "StalePackWarning", "open_clip"]


class StalePackWarning(UserWarning):
    """A packed depth exists but no longer matches its PNGs; the PNGs are used instead."""


def _raise_first(problems: list[ClipFormatError]) -> None:
    if not problems:
        return
    first = problems[0]
    if len(problems) == 1:
        raise first
    raise ClipFormatError(
        first.file,
        first.field,
        f"{first.message} (and {len(problems) - 1} more problem(s); run `egoloc validate`)",
    )


def _check_index(t: int, num_frames: int) -> int:
    t = int(t)
    if not 0 <= t < num_frames:
        raise IndexError(f"frame {t} is outside [0, {num_frames})")
    return t


def _output(out: np.ndarray | None, shape: tuple[int, ...], dtype: type) -> np.ndarray:
    if out is None:
        return np.empty(shape, dtype=dtype)
    if out.shape != shape or out.dtype != dtype or not out.flags.c_contiguous:
        raise ValueError(
            f"out must be a C-contiguous {np.dtype(dtype)} array of shape {shape}, got "
            f"{out.dtype} {out.shape}"
        )
    return out


class ClipReader:
    """One clip folder, opened. Build it with `open_clip`.

    Frames are decoded on demand; `rgb_frames` and `depth_stack` decode many at once in the
    thread pool given to `open_clip` (default: the shared decode pool).
    """

    def __init__(
        self,
        path: Path,
        meta: ClipMeta,
        *,
        rel: str,
        rgb_files: dict[int, str] | None,
        depth_files: dict[int, str] | None,
        pool: Executor | None = None,
        use_packed: bool = True,
    ) -> None:
        self.path = path
        self.name = path.name
        self.rel = rel
        self.meta = meta
        self._rgb_files = rgb_files
        self._depth_files = depth_files
        self._pool = pool
        self._video: VideoFrames | None = None
        if rgb_files is None:
            self._video = VideoFrames(
                path / "rgb.mp4", f"{rel}/rgb.mp4", size=(meta.height, meta.width)
            )
        self._lock = threading.Lock()
        self._packed: pack.PackedDepthState | None = (
            None if use_packed else pack.PackedDepthState("absent", "", "not asked for")
        )
        self._hands: tuple[HandFrame, ...] | None = None
        self._unit = np.float32(meta.depth_unit_m or 0.0)

    def __repr__(self) -> str:
        return (
            f"ClipReader({self.rel!r}, frames={self.num_frames}, "
            f"{self.meta.width}x{self.meta.height}, depth={self.has_depth})"
        )

    def __enter__(self) -> ClipReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the video decoder and its frame cache, if any."""
        if self._video is not None:
            self._video.close()

    @property
    def num_frames(self) -> int:
        return self.meta.num_frames

    @property
    def has_depth(self) -> bool:
        return self._depth_files is not None

    @property
    def has_hands(self) -> bool:
        return (self.path / "hands.json").is_file()

    @property
    def rgb_source(self) -> Literal["frames", "mp4"]:
        return "mp4" if self._video is not None else "frames"

    @property
    def depth_source(self) -> Literal["packed", "png"] | None:
        """Where depth comes from: the packed memory map, the PNGs, or None (RGB-only)."""
        if not self.has_depth:
            return None
        return "packed" if self._packed_array() is not None else "png"

    def _packed_array(self) -> np.ndarray | None:
        with self._lock:
            if self._packed is None:
                self._packed = pack.packed_depth_state(self.path, self.meta, rel=self.rel)
                if self._packed.status in ("stale", "broken"):
                    warnings.warn(
                        f"{self._packed.file}: {self._packed.status} packed depth "
                        f"({self._packed.reason}); decoding the depth PNGs instead. "
                        "Run `egoloc pack` to refresh it.",
                        StalePackWarning,
                        stacklevel=4,
                    )
            return self._packed.array

    def _indices(self, indices: Sequence[int] | None) -> list[int]:
        if indices is None:
            return list(range(self.num_frames))
        return [_check_index(t, self.num_frames) for t in indices]

    # RGB

    def read_rgb(self, t: int) -> np.ndarray:
        """Frame `t` as uint8 [H, W, 3] in RGB order."""
        t = _check_index(t, self.num_frames)
        size = (self.meta.height, self.meta.width)
        if self._video is not None:
            return self._video.read(t).copy()
        assert self._rgb_files is not None  # set whenever there is no video
        name = self._rgb_files[t]
        path = self.path / "rgb" / name
        return decode_rgb_bytes(
            path.read_bytes(), name.rsplit(".", 1)[1], f"{self.rel}/rgb/{name}", size=size
        )

    def rgb_frames(
        self, indices: Sequence[int] | None = None, *, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Frames at `indices` (default: all) as uint8 [N, H, W, 3] RGB.

        `out`, if given, is filled and returned: reusing one buffer across clips saves the
        page faults of a fresh allocation, which cost as much as reading packed data.
        """
        idx = self._indices(indices)
        out = _output(out, (len(idx), self.meta.height, self.meta.width, 3), np.uint8)
        if self._video is not None:
            # A video decodes forward in one stream; threads would only fight over its lock.
            for i, frame in enumerate(self._video.read_many(idx)):
                out[i] = frame
            return out

        def one(i: int) -> None:
            out[i] = self.read_rgb(idx[i])

        map_in_pool(one, range(len(idx)), self._pool)
        return out

    # Depth

    def _require_depth(self) -> None:
        if not self.has_depth:
            raise ClipFormatError(
                f"{self.rel}/depth", None, "this clip has no depth (RGB-only); use the 2D mode"
            )

    def depth_png_raw(self, t: int) -> np.ndarray:
        """The raw uint16 [H, W] values of depth PNG `t`, always decoded from the PNG."""
        self._require_depth()
        t = _check_index(t, self.num_frames)
        assert self._depth_files is not None  # checked by _require_depth
        name = self._depth_files[t]
        return decode_depth_bytes(
            (self.path / "depth" / name).read_bytes(),
            f"{self.rel}/depth/{name}",
            size=(self.meta.height, self.meta.width),
        )

    def _metres(self, raw: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        return np.multiply(raw, self._unit, out=out, dtype=np.float32)

    def read_depth(self, t: int) -> np.ndarray:
        """Depth of frame `t` as float32 [H, W] metres; 0 means no reading."""
        self._require_depth()
        t = _check_index(t, self.num_frames)
        packed = self._packed_array()
        raw = packed[t] if packed is not None else self.depth_png_raw(t)
        return self._metres(raw)

    def depth_stack(
        self, indices: Sequence[int] | None = None, *, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Depth at `indices` (default: all) as float32 [N, H, W] metres (`out`: as rgb_frames)."""
        self._require_depth()
        idx = self._indices(indices)
        out = _output(out, (len(idx), self.meta.height, self.meta.width), np.float32)
        packed = self._packed_array()
        if packed is None:

            def one(i: int) -> None:
                self._metres(self.depth_png_raw(idx[i]), out[i])

            map_in_pool(one, range(len(idx)), self._pool)
            return out

        # A packed frame converts in well under a millisecond, less than a task's overhead: give
        # each worker a run of frames. NumPy releases the GIL inside each multiply.
        per_task = max(1, (2**22) // max(1, self.meta.height * self.meta.width))

        def run(start: int) -> None:
            for i in range(start, min(start + per_task, len(idx))):
                self._metres(packed[idx[i]], out[i])

        map_in_pool(run, range(0, len(idx), per_task), self._pool)
        return out

    # Side files

    def hands(self) -> tuple[HandFrame, ...] | None:
        """The frames of hands.json, checked, or None when the clip has no hands file."""
        if self._hands is None and self.has_hands:
            file = f"{self.rel}/hands.json"
            hands, problems = check_hands(
                load_json_strict(self.path / "hands.json", file),
                file,
                num_frames=self.num_frames,
                width=self.meta.width,
                height=self.meta.height,
            )
            _raise_first(problems)
            self._hands = hands
        return self._hands

    def read_annotations(self) -> Annotations | None:
        """Ground truth from annotations.json, or None. For evaluation only: the pipeline must
        not call this."""
        path = self.path / "annotations.json"
        if not path.is_file():
            return None
        file = f"{self.rel}/annotations.json"
        ann, problems = check_annotations(
            load_json_strict(path, file), file, num_frames=self.num_frames
        )
        _raise_first(problems)
        return ann

    def load(self) -> Clip:
        """The whole clip in memory (without annotations: see `read_annotations`)."""
        return Clip(
            name=self.name,
            meta=self.meta,
            rgb=self.rgb_frames(),
            depth=self.depth_stack() if self.has_depth else None,
            hands=self.hands(),
        )


def open_clip(
    path: str | os.PathLike[str],
    *,
    root: str | os.PathLike[str] | None = None,
    pool: Executor | None = None,
    use_packed: bool = True,
) -> ClipReader:
    """Open the clip folder at `path`, checking meta.json and that every frame file is present.

    Raises ClipFormatError naming the file (relative to `root`, default the clip's parent, that
    is its corpus) and the field. `pool` decodes frames (default: the shared decode pool).
    `use_packed=False` ignores a packed depth and always decodes the PNGs.
    """
    clip = Path(path)
    rel = relative_name(clip, Path(root) if root is not None else clip.parent)
    if not clip.is_dir():
        raise ClipFormatError(rel, None, "not a clip folder")
    meta_file = f"{rel}/meta.json"
    meta, problems = check_meta(load_json_strict(clip / "meta.json", meta_file), meta_file)
    _raise_first(problems)
    assert meta is not None  # no problems means a meta

    rgb_dir, mp4 = clip / "rgb", clip / "rgb.mp4"
    rgb_files: dict[int, str] | None = None
    if rgb_dir.is_dir() and mp4.exists():
        raise ClipFormatError(f"{rel}/rgb.mp4", None, "both rgb/ and rgb.mp4 exist; keep one")
    if rgb_dir.is_dir():
        listing = list_frames(rgb_dir, f"{rel}/rgb", RGB_EXTS, meta.num_frames)
        _raise_first(listing.count_problems)
        rgb_files = listing.frames
    elif not mp4.is_file():
        raise ClipFormatError(f"{rel}/rgb", None, "no RGB frames: need rgb/ or rgb.mp4")

    depth_files: dict[int, str] | None = None
    if (clip / "depth").is_dir():
        if meta.depth_unit_m is None:
            raise ClipFormatError(
                meta_file, "depth_unit_m", "is null but the clip has a depth/ folder"
            )
        listing = list_frames(clip / "depth", f"{rel}/depth", DEPTH_EXTS, meta.num_frames)
        _raise_first(listing.count_problems)
        depth_files = listing.frames
    return ClipReader(
        clip,
        meta,
        rel=rel,
        rgb_files=rgb_files,
        depth_files=depth_files,
        pool=pool,
        use_packed=use_packed,
    )
