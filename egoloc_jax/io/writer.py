"""Writes clips in format v1. The layout is DESIGN.md section 3."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Literal

import numpy as np

from egoloc_jax.io.types import HANDS_FORMAT, Clip, ClipFormatError
from egoloc_jax.io.video import map_in_pool

__all__ = ["frame_name", "write_clip", "write_json_atomic"]

DEPTH_UINT16_MAX = np.iinfo(np.uint16).max


def frame_name(t: int, ext: str) -> str:
    return f"{t:06d}.{ext}"


def write_json_atomic(path: Path, payload: Any) -> None:
    """Write JSON through a temporary file and a rename, so a crash never leaves half a file."""
    tmp = path.with_name(path.name + ".tmp")
    # allow_nan=False: NaN is not JSON, and the reader rejects it; refuse to write it in the first place.
    tmp.write_text(json.dumps(payload, indent=1, allow_nan=False))
    os.replace(tmp, path)


def depth_to_uint16(depth_m: np.ndarray, depth_unit_m: float) -> np.ndarray:
    scaled = np.rint(np.nan_to_num(depth_m, nan=0.0, posinf=0.0, neginf=0.0) / depth_unit_m)
    # Readings beyond the uint16 range cannot be stored; a sensor reports them as no reading.
    scaled[(scaled < 0) | (scaled > DEPTH_UINT16_MAX)] = 0
    return scaled.astype(np.uint16)


def _write_frame(target: Path, image: np.ndarray, params: list[int]) -> None:
    import cv2

    if not cv2.imwrite(str(target), image, params):
        raise OSError(f"{target}: OpenCV could not write the frame")


def _write_mp4(target: Path, rgb: np.ndarray, fps: float) -> None:
    import cv2

    height, width = rgb.shape[1:3]
    writer = cv2.VideoWriter(str(target), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    if not writer.isOpened():
        raise OSError(f"{target}: OpenCV could not open an mp4v writer")
    try:
        for frame in rgb:
            writer.write(np.ascontiguousarray(frame[:, :, ::-1]))
    finally:
        writer.release()


def write_clip(
    clip: Clip,
    path: str | os.PathLike[str],
    *,
    jpeg_quality: int = 92,
    rgb_format: Literal["jpg", "png", "mp4"] = "jpg",
) -> Path:
    """Write `clip` as a clip folder at `path` (created) and return the folder's path.

    RGB goes as JPEG frames (or lossless PNG frames, or one lossy mp4v `rgb.mp4`), depth as uint16
    PNGs in units of `meta.depth_unit_m`. Frames are encoded in the shared decode pool.
    """
    import cv2

    out = Path(path)
    meta = clip.meta
    num_frames = meta.num_frames
    if rgb_format not in ("jpg", "png", "mp4"):
        raise ValueError(f"rgb_format must be 'jpg', 'png' or 'mp4', got {rgb_format!r}")
    if clip.rgb.shape != (num_frames, meta.height, meta.width, 3) or clip.rgb.dtype != np.uint8:
        raise ClipFormatError(
            str(out),
            "rgb",
            f"expected uint8 {(num_frames, meta.height, meta.width, 3)}, got "
            f"{clip.rgb.dtype} {clip.rgb.shape}",
        )
    if clip.depth is not None:
        if meta.depth_unit_m is None:
            raise ClipFormatError(
                str(out / "meta.json"), "depth_unit_m", "depth given without a unit"
            )
        if clip.depth.shape != (num_frames, meta.height, meta.width):
            raise ClipFormatError(
                str(out),
                "depth",
                f"expected {(num_frames, meta.height, meta.width)}, got {clip.depth.shape}",
            )
    if clip.hands is not None and len(clip.hands) != num_frames:
        raise ClipFormatError(
            str(out / "hands.json"), "frames", f"{len(clip.hands)} != {num_frames}"
        )

    out.mkdir(parents=True, exist_ok=True)
    jobs: list[tuple[Path, np.ndarray, list[int]]] = []
    if rgb_format == "mp4":
        _write_mp4(out / "rgb.mp4", clip.rgb, meta.fps)
    else:
        (out / "rgb").mkdir(exist_ok=True)
        params = (
            [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality]
            if rgb_format == "jpg"
            else [cv2.IMWRITE_PNG_COMPRESSION, 1]
        )
        for t in range(num_frames):
            bgr = np.ascontiguousarray(clip.rgb[t, :, :, ::-1])
            jobs.append((out / "rgb" / frame_name(t, rgb_format), bgr, params))
    if clip.depth is not None:
        (out / "depth").mkdir(exist_ok=True)
        depth_unit_m = float(meta.depth_unit_m or 0.0)
        for t in range(num_frames):
            jobs.append(
                (
                    out / "depth" / frame_name(t, "png"),
                    depth_to_uint16(clip.depth[t], depth_unit_m),
                    [cv2.IMWRITE_PNG_COMPRESSION, 1],
                )
            )
    map_in_pool(lambda job: _write_frame(*job), jobs)
    if clip.hands is not None:
        write_json_atomic(
            out / "hands.json",
            {"format": HANDS_FORMAT, "frames": [h.to_json() for h in clip.hands]},
        )
    if clip.annotations is not None:
        write_json_atomic(out / "annotations.json", clip.annotations.to_json())
    # meta.json last: a folder with a meta.json is a complete clip.
    write_json_atomic(out / "meta.json", meta.to_json())
    return out
