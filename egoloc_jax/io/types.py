"""In-memory types of the clip format, version 1 (DESIGN.md section 3).

These are plain frozen dataclasses over NumPy arrays. Readers return them, writers take them, and the
synthetic world builds them. Nothing here touches the disk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from egoloc_jax.errors import FileFieldError

CLIP_FORMAT = "egoloc-clip/1"
HANDS_FORMAT = "egoloc-hands/1"


class ClipFormatError(FileFieldError):
    """A clip violates the format. It names the file and the field at fault."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels; pixel centres sit at integer coordinates (OpenCV)."""

    fx: float
    fy: float
    cx: float
    cy: float

    def matrix(self) -> np.ndarray:
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64
        )

    def to_json(self) -> dict[str, float]:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}


@dataclass(frozen=True)
class ClipMeta:
    """The contents of `meta.json`.

    `intrinsics_guessed` is True when the intrinsics are a documented fallback rather than a
    calibration (RGB-only imports); `depth_unit_m` is None for RGB-only clips.
    """

    fps: float
    width: int
    height: int
    num_frames: int
    intrinsics: Intrinsics
    depth_unit_m: float | None = 0.001
    intrinsics_guessed: bool = False
    source: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "format": CLIP_FORMAT,
            "fps": self.fps,
            "width": self.width,
            "height": self.height,
            "num_frames": self.num_frames,
            "intrinsics": self.intrinsics.to_json(),
            "depth_unit_m": self.depth_unit_m,
        }
        if self.intrinsics_guessed:
            out["intrinsics_guessed"] = True
        if self.source is not None:
            out["source"] = self.source
        out.update(self.extra)
        return out


Point2 = tuple[float, float]
Box = tuple[float, float, float, float]


@dataclass(frozen=True)
class HandFrame:
    """One frame of `hands.json`. Missing detections are None, never guessed."""

    t: int
    wrist: Point2 | None
    bbox: Box | None = None
    thumb_tip: Point2 | None = None
    index_tip: Point2 | None = None
    score: float = 0.0

    def to_json(self) -> dict[str, Any]:
        def opt(v: tuple[float, ...] | None) -> list[float] | None:
            return None if v is None else [float(x) for x in v]

        return {
            "t": int(self.t),
            "wrist": opt(self.wrist),
            "bbox": opt(self.bbox),
            "thumb_tip": opt(self.thumb_tip),
            "index_tip": opt(self.index_tip),
            "score": float(self.score),
        }


@dataclass(frozen=True)
class Annotations:
    """Ground truth transitions, sorted frame indices from 0. Only evaluation reads these."""

    contact: tuple[int, ...]
    separation: tuple[int, ...]

    def to_json(self) -> dict[str, list[int]]:
        return {"contact": list(self.contact), "separation": list(self.separation)}


@dataclass(frozen=True)
class Clip:
    """A whole clip in memory.

    rgb: uint8 [T, H, W, 3] in RGB order. depth: float32 [T, H, W] metres, 0 = no reading, or None for
    RGB-only clips. hands: one HandFrame per frame, or None when the clip has no hand source yet.
    """

    name: str
    meta: ClipMeta
    rgb: np.ndarray
    depth: np.ndarray | None = None
    hands: tuple[HandFrame, ...] | None = None
    annotations: Annotations | None = None

    @property
    def has_depth(self) -> bool:
        return self.depth is not None


def is_finite_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
