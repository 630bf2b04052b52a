"""Validation of the clip format, version 1: every check, with errors that name the file and field.

The schema checkers here return a list of problems rather than raise at the first, so that
`egoloc validate` reports all that is wrong with a clip in one pass; the reader calls the same
checkers and raises the first problem. `validate_clip` decodes every frame.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Iterable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from egoloc_jax.io import pack
from egoloc_jax.io.types import (
    CLIP_FORMAT,
    HANDS_FORMAT,
    Annotations,
    ClipFormatError,
    ClipMeta,
    HandFrame,
    Intrinsics,
    is_finite_number,
)
from egoloc_jax.io.video import (
    FrameCache,
    VideoFrames,
    decode_depth_bytes,
    decode_rgb_bytes,
    map_in_pool,
)

__all__ = [
    "FrameListing",
    "check_annotations",
    "check_hands",
    "check_meta",
    "list_frames",
    "load_json_strict",
    "relative_name",
    "validate_clip",
]

RGB_EXTS = ("jpg", "jpeg", "png")
DEPTH_EXTS = ("png",)
_FRAME_RE = re.compile(r"^(\d{6,})\.([A-Za-z]+)$")
META_KEYS = (
    "format",
    "fps",
    "width",
    "height",
    "num_frames",
    "intrinsics",
    "depth_unit_m",
    "intrinsics_guessed",
    "source",
)
# A wrist this far outside the image is a broken hand source, not a hand partly out of view.
WRIST_MARGIN = 1.0


def relative_name(path: Path, root: Path | None) -> str:
    """`path` relative to `root` in POSIX form, the way errors name files."""
    if root is None:
        return path.as_posix()
    try:
        return Path(os.path.relpath(path, root)).as_posix()
    except ValueError:  # another drive on Windows
        return path.as_posix()


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _strict_float(text: str) -> float:
    value = float(text)
    if not np.isfinite(value):  # 1e999 parses to inf
        raise ValueError(f"{text} overflows to infinity")
    return value


def load_json_strict(path: Path, file: str) -> Any:
    """Parse a JSON file, rejecting NaN and Infinity (which Python's json accepts by default)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ClipFormatError(file, None, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ClipFormatError(file, None, f"cannot read: {exc}") from None
    try:
        return json.loads(text, parse_constant=_reject_constant, parse_float=_strict_float)
    except ValueError as exc:
        raise ClipFormatError(file, "json", f"invalid JSON: {exc}") from None


def _positive_int(obj: dict[str, Any], key: str, file: str, problems: list) -> int | None:
    value = obj.get(key)
    if key not in obj:
        problems.append(ClipFormatError(file, key, "missing"))
    elif not isinstance(value, int) or isinstance(value, bool):
        problems.append(ClipFormatError(file, key, f"must be an integer, got {value!r}"))
    elif value <= 0:
        problems.append(ClipFormatError(file, key, f"must be positive, got {value}"))
    else:
        return value
    return None


def meta_dims(obj: Any) -> tuple[int, int, int] | None:
    """(num_frames, height, width) when those three fields are valid, even if others are not."""
    if not isinstance(obj, dict):
        return None
    problems: list[ClipFormatError] = []
    dims = [_positive_int(obj, k, "", problems) for k in ("num_frames", "height", "width")]
    return None if problems else (dims[0], dims[1], dims[2])  # type: ignore[return-value]


def check_meta(obj: Any, file: str) -> tuple[ClipMeta | None, list[ClipFormatError]]:
    """Check a parsed meta.json; return the meta (None if any field is bad) and every problem."""
    if not isinstance(obj, dict):
        return None, [
            ClipFormatError(file, None, f"must be a JSON object, got {type(obj).__name__}")
        ]
    problems: list[ClipFormatError] = []
    fmt = obj.get("format")
    if "format" not in obj:
        problems.append(ClipFormatError(file, "format", f"missing (expected {CLIP_FORMAT!r})"))
    elif fmt != CLIP_FORMAT:
        problems.append(
            ClipFormatError(file, "format", f"unsupported format {fmt!r}, expected {CLIP_FORMAT!r}")
        )
    fps = obj.get("fps")
    if "fps" not in obj:
        problems.append(ClipFormatError(file, "fps", "missing"))
    elif not is_finite_number(fps) or fps <= 0:
        problems.append(ClipFormatError(file, "fps", f"must be a positive number, got {fps!r}"))
    width = _positive_int(obj, "width", file, problems)
    height = _positive_int(obj, "height", file, problems)
    num_frames = _positive_int(obj, "num_frames", file, problems)

    intrinsics = None
    raw_k = obj.get("intrinsics")
    if "intrinsics" not in obj:
        problems.append(ClipFormatError(file, "intrinsics", "missing"))
    elif not isinstance(raw_k, dict):
        problems.append(ClipFormatError(file, "intrinsics", f"must be an object, got {raw_k!r}"))
    else:
        values = {}
        for key in ("fx", "fy", "cx", "cy"):
            value = raw_k.get(key)
            if key not in raw_k:
                problems.append(ClipFormatError(file, f"intrinsics.{key}", "missing"))
            elif not is_finite_number(value):
                problems.append(
                    ClipFormatError(
                        file, f"intrinsics.{key}", f"must be a finite number, got {value!r}"
                    )
                )
            elif key in ("fx", "fy") and value <= 0:
                problems.append(
                    ClipFormatError(file, f"intrinsics.{key}", f"must be positive, got {value}")
                )
            else:
                values[key] = float(value)
        if len(values) == 4:
            intrinsics = Intrinsics(**values)

    unit = obj.get("depth_unit_m")
    if "depth_unit_m" not in obj:
        problems.append(ClipFormatError(file, "depth_unit_m", "missing (null for RGB-only clips)"))
    elif unit is not None and (not is_finite_number(unit) or unit <= 0):
        problems.append(
            ClipFormatError(
                file, "depth_unit_m", f"must be a positive number or null, got {unit!r}"
            )
        )
    guessed = obj.get("intrinsics_guessed", False)
    if not isinstance(guessed, bool):
        problems.append(
            ClipFormatError(file, "intrinsics_guessed", f"must be true or false, got {guessed!r}")
        )
    source = obj.get("source")
    if source is not None and not isinstance(source, str):
        problems.append(ClipFormatError(file, "source", f"must be a string, got {source!r}"))
    if problems:
        return None, problems
    meta = ClipMeta(
        fps=float(fps),
        width=width,  # type: ignore[arg-type]
        height=height,  # type: ignore[arg-type]
        num_frames=num_frames,  # type: ignore[arg-type]
        intrinsics=intrinsics,  # type: ignore[arg-type]
        depth_unit_m=None if unit is None else float(unit),
        intrinsics_guessed=guessed,
        source=source,
        extra={k: v for k, v in obj.items() if k not in META_KEYS},
    )
    return meta, []


def _point(value: Any, n: int) -> tuple[float, ...] | str | None:
    """A list of `n` finite numbers as a tuple, None for null, or a message saying what is wrong."""
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != n:
        return f"must be null or a list of {n} numbers, got {value!r}"
    if not all(is_finite_number(x) for x in value):
        return f"must hold finite numbers, got {value!r}"
    return tuple(float(x) for x in value)


def check_hands(
    obj: Any, file: str, *, num_frames: int, width: int, height: int
) -> tuple[tuple[HandFrame, ...] | None, list[ClipFormatError]]:
    """Check a parsed hands.json: one frame per video frame, t = 0..T-1 in order, sane pixels."""
    problems: list[ClipFormatError] = []
    if isinstance(obj, list):
        frames = obj
    elif isinstance(obj, dict):
        if obj.get("format") != HANDS_FORMAT:
            problems.append(
                ClipFormatError(
                    file, "format", f"expected {HANDS_FORMAT!r}, got {obj.get('format')!r}"
                )
            )
        frames = obj.get("frames")
        if not isinstance(frames, list):
            problems.append(ClipFormatError(file, "frames", f"must be a list, got {frames!r}"))
            return None, problems
    else:
        return None, [ClipFormatError(file, None, "must be an object or a list of frames")]
    if len(frames) != num_frames:
        problems.append(
            ClipFormatError(file, "frames", f"{len(frames)} frames, meta.json says {num_frames}")
        )
    lo_u, hi_u = -WRIST_MARGIN * width, (1 + WRIST_MARGIN) * width
    lo_v, hi_v = -WRIST_MARGIN * height, (1 + WRIST_MARGIN) * height
    out: list[HandFrame] = []
    for i, frame in enumerate(frames):
        where = f"frames[{i}]"
        if not isinstance(frame, dict):
            problems.append(ClipFormatError(file, where, "must be an object"))
            continue
        before = len(problems)
        t = frame.get("t")
        if not isinstance(t, int) or isinstance(t, bool):
            problems.append(ClipFormatError(file, f"{where}.t", f"must be an integer, got {t!r}"))
        elif t != i:
            problems.append(
                ClipFormatError(file, f"{where}.t", f"is {t}, expected {i} (frames run 0..T-1)")
            )
        parsed: dict[str, Any] = {}
        for key, n in (("wrist", 2), ("bbox", 4), ("thumb_tip", 2), ("index_tip", 2)):
            if key == "wrist" and key not in frame:
                problems.append(ClipFormatError(file, f"{where}.wrist", "missing (null if unseen)"))
                continue
            value = _point(frame.get(key), n)
            if isinstance(value, str):
                problems.append(ClipFormatError(file, f"{where}.{key}", value))
                continue
            parsed[key] = value
        wrist = parsed.get("wrist")
        if wrist is not None and not (lo_u <= wrist[0] <= hi_u and lo_v <= wrist[1] <= hi_v):
            problems.append(
                ClipFormatError(
                    file,
                    f"{where}.wrist",
                    f"{list(wrist)} is far outside the {width}x{height} image",
                )
            )
        box = parsed.get("bbox")
        if box is not None and (box[2] < box[0] or box[3] < box[1]):
            problems.append(
                ClipFormatError(file, f"{where}.bbox", f"{list(box)} must satisfy x0<=x1, y0<=y1")
            )
        score = frame.get("score", 0.0)
        if not is_finite_number(score):
            problems.append(
                ClipFormatError(file, f"{where}.score", f"must be a finite number, got {score!r}")
            )
        if len(problems) == before:
            out.append(
                HandFrame(
                    t=t,  # type: ignore[arg-type]
                    wrist=wrist,  # type: ignore[arg-type]
                    bbox=box,  # type: ignore[arg-type]
                    thumb_tip=parsed.get("thumb_tip"),  # type: ignore[arg-type]
                    index_tip=parsed.get("index_tip"),  # type: ignore[arg-type]
                    score=float(score),
                )
            )
    return (None, problems) if problems else (tuple(out), [])


def check_annotations(
    obj: Any, file: str, *, num_frames: int
) -> tuple[Annotations | None, list[ClipFormatError]]:
    """Check a parsed annotations.json: sorted, distinct frame indices in [0, num_frames)."""
    if not isinstance(obj, dict):
        return None, [ClipFormatError(file, None, "must be a JSON object")]
    problems: list[ClipFormatError] = []
    lists: dict[str, tuple[int, ...]] = {}
    for key in ("contact", "separation"):
        values = obj.get(key)
        if key not in obj:
            problems.append(ClipFormatError(file, key, "missing (use [] for none)"))
            continue
        if not isinstance(values, list):
            problems.append(ClipFormatError(file, key, f"must be a list, got {values!r}"))
            continue
        before = len(problems)
        for i, t in enumerate(values):
            if not isinstance(t, int) or isinstance(t, bool):
                problems.append(
                    ClipFormatError(file, f"{key}[{i}]", f"must be an integer, got {t!r}")
                )
            elif not 0 <= t < num_frames:
                problems.append(
                    ClipFormatError(file, f"{key}[{i}]", f"{t} is outside [0, {num_frames})")
                )
            elif i > 0 and isinstance(values[i - 1], int) and t <= values[i - 1]:
                kind = "duplicated" if t == values[i - 1] else "out of order"
                problems.append(
                    ClipFormatError(
                        file, f"{key}[{i}]", f"{t} is {kind} (after {values[i - 1]}); must increase"
                    )
                )
        if len(problems) == before:
            lists[key] = tuple(values)
    if problems:
        return None, problems
    return Annotations(contact=lists["contact"], separation=lists["separation"]), []


@dataclass(frozen=True)
class FrameListing:
    """The numbered frame files of one folder.

    frames maps a frame index to its file name; count_problems are missing, extra and duplicate
    frames; strays are files whose names are not frames at all (the reader ignores those).
    """

    frames: dict[int, str]
    count_problems: list[ClipFormatError] = field(default_factory=list)
    strays: list[ClipFormatError] = field(default_factory=list)


def _ranges(indices: Iterable[int]) -> str:
    """`[0, 1, 2, 5, 7, 8]` as '000000-000002, 000005, 000007-000008'."""
    parts: list[str] = []
    run: list[int] = []
    for t in sorted(indices):
        if run and t == run[-1] + 1:
            run.append(t)
            continue
        if run:
            parts.append(f"{run[0]:06d}" if len(run) == 1 else f"{run[0]:06d}-{run[-1]:06d}")
        run = [t]
    if run:
        parts.append(f"{run[0]:06d}" if len(run) == 1 else f"{run[0]:06d}-{run[-1]:06d}")
    return ", ".join(parts)


def list_frames(folder: Path, rel: str, exts: tuple[str, ...], num_frames: int) -> FrameListing:
    """List `folder`'s NNNNNN.ext frames and check that they are exactly 0..num_frames-1."""
    frames: dict[int, str] = {}
    count_problems: list[ClipFormatError] = []
    strays: list[ClipFormatError] = []
    try:
        names = sorted(os.listdir(folder))
    except OSError as exc:
        return FrameListing({}, [ClipFormatError(rel, None, f"cannot list: {exc}")])
    for name in names:
        if name.startswith("."):
            continue
        match = _FRAME_RE.match(name)
        if match is None or match.group(2).lower() not in exts:
            if not (folder / name).is_dir():
                strays.append(
                    ClipFormatError(
                        f"{rel}/{name}", "name", f"not a frame (expected NNNNNN.{'|'.join(exts)})"
                    )
                )
            continue
        t = int(match.group(1))
        if t in frames:
            count_problems.append(
                ClipFormatError(f"{rel}/{name}", "name", f"frame {t} also stored as {frames[t]}")
            )
            continue
        frames[t] = name
    missing = [t for t in range(num_frames) if t not in frames]
    extra = [t for t in frames if t >= num_frames]
    if missing:
        count_problems.append(
            ClipFormatError(
                rel,
                "num_frames",
                f"{len(missing)} missing frame(s): {_ranges(missing)} "
                f"(meta.json says {num_frames} frames, found {len(frames)})",
            )
        )
    if extra:
        count_problems.append(
            ClipFormatError(
                rel,
                "num_frames",
                f"{len(extra)} extra frame(s) beyond {num_frames - 1:06d}: {_ranges(extra)}",
            )
        )
    return FrameListing(frames, count_problems, strays)


def _guard(fn: Callable[[], None], file: str) -> list[ClipFormatError]:
    try:
        fn()
    except ClipFormatError as exc:
        return [exc]
    except OSError as exc:
        return [ClipFormatError(file, None, f"cannot read: {exc}")]
    return []


def _check_json_file(
    path: Path, file: str, check: Callable[[Any], tuple[Any, list[ClipFormatError]]]
) -> list[ClipFormatError]:
    try:
        obj = load_json_strict(path, file)
    except ClipFormatError as exc:
        return [exc]
    return check(obj)[1]


def validate_clip(
    path: str | os.PathLike[str],
    *,
    root: str | os.PathLike[str] | None = None,
    pool: Executor | None = None,
) -> list[ClipFormatError]:
    """Check one clip folder completely, decoding every frame; return every problem found.

    Files are named relative to `root` (default: the clip's parent, i.e. its corpus). An empty
    list means the clip is valid. A fresh packed depth is compared with the PNGs it came from.
    """
    clip = Path(path)
    rel = relative_name(clip, Path(root) if root is not None else clip.parent)
    if not clip.is_dir():
        return [ClipFormatError(rel, None, "not a folder")]
    problems: list[ClipFormatError] = []
    meta_file = f"{rel}/meta.json"
    raw_meta: Any = None
    try:
        raw_meta = load_json_strict(clip / "meta.json", meta_file)
    except ClipFormatError as exc:
        problems.append(exc)
    meta: ClipMeta | None = None
    if raw_meta is not None:
        meta, meta_problems = check_meta(raw_meta, meta_file)
        problems += meta_problems
    dims = meta_dims(raw_meta)
    if dims is None:
        # Without frame count and size nothing else can be checked against anything.
        return problems
    num_frames, height, width = dims
    size = (height, width)

    tasks: list[Callable[[], list[ClipFormatError]]] = []
    rgb_dir, mp4 = clip / "rgb", clip / "rgb.mp4"
    if rgb_dir.is_dir() and mp4.exists():
        problems.append(
            ClipFormatError(f"{rel}/rgb.mp4", None, "both rgb/ and rgb.mp4 exist; keep one")
        )
    elif rgb_dir.is_dir():
        listing = list_frames(rgb_dir, f"{rel}/rgb", RGB_EXTS, num_frames)
        problems += listing.count_problems + listing.strays
        for _t, name in sorted(listing.frames.items()):
            file = f"{rel}/rgb/{name}"
            ext = name.rsplit(".", 1)[1]

            def check_rgb(p: Path = rgb_dir / name, f: str = file, e: str = ext) -> None:
                decode_rgb_bytes(p.read_bytes(), e, f, size=size)

            tasks.append(lambda c=check_rgb, f=file: _guard(c, f))
    elif mp4.is_file():

        def check_mp4() -> None:
            video = VideoFrames(mp4, f"{rel}/rgb.mp4", size=size, cache=FrameCache(0))
            try:
                count = video.count_frames()
            finally:
                video.close()
            if count != num_frames:
                raise ClipFormatError(
                    f"{rel}/rgb.mp4",
                    "num_frames",
                    f"video has {count} frames, meta.json says {num_frames}",
                )

        tasks.append(lambda: _guard(check_mp4, f"{rel}/rgb.mp4"))
    else:
        problems.append(ClipFormatError(f"{rel}/rgb", None, "no RGB frames: need rgb/ or rgb.mp4"))

    depth_dir = clip / "depth"
    unit = raw_meta.get("depth_unit_m") if isinstance(raw_meta, dict) else None
    if depth_dir.is_dir():
        if unit is None:
            problems.append(
                ClipFormatError(
                    meta_file, "depth_unit_m", "is null but the clip has a depth/ folder"
                )
            )
        listing = list_frames(depth_dir, f"{rel}/depth", DEPTH_EXTS, num_frames)
        problems += listing.count_problems + listing.strays
        packed = None
        if meta is not None and not listing.count_problems:
            state = pack.packed_depth_state(clip, meta, rel=rel)
            if state.status == "fresh":
                packed = state.array
            elif state.status == "broken":
                problems.append(ClipFormatError(state.file, "packed", state.reason))
        for t, name in sorted(listing.frames.items()):
            file = f"{rel}/depth/{name}"

            def check_depth(
                p: Path = depth_dir / name, f: str = file, t: int = t, n: str = name
            ) -> None:
                raw = decode_depth_bytes(p.read_bytes(), f, size=size)
                if packed is not None and not np.array_equal(packed[t], raw):
                    raise ClipFormatError(
                        f"{rel}/{pack.PACK_DIR}/{pack.DEPTH_FILE}",
                        f"frame {t}",
                        f"differs from {n} although the pack's fingerprint is fresh",
                    )

            tasks.append(lambda c=check_depth, f=file: _guard(c, f))

    hands_path = clip / "hands.json"
    if hands_path.exists():
        problems += _check_json_file(
            hands_path,
            f"{rel}/hands.json",
            lambda obj: check_hands(
                obj, f"{rel}/hands.json", num_frames=num_frames, width=width, height=height
            ),
        )
    ann_path = clip / "annotations.json"
    if ann_path.exists():
        problems += _check_json_file(
            ann_path,
            f"{rel}/annotations.json",
            lambda obj: check_annotations(obj, f"{rel}/annotations.json", num_frames=num_frames),
        )
    for found in map_in_pool(lambda task: task(), tasks, pool):
        problems += found
    return problems
