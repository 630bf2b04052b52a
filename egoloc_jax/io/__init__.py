"""The clip format, version 1: types, reader, writer and validation (DESIGN.md section 3)."""

from egoloc_jax.io.types import (
    CLIP_FORMAT,
    HANDS_FORMAT,
    Annotations,
    Clip,
    ClipFormatError,
    ClipMeta,
    HandFrame,
    Intrinsics,
)
from egoloc_jax.io.writer import write_clip

__all__ = [
    "CLIP_FORMAT",
    "HANDS_FORMAT",
    "Annotations",
    "Clip",
    "ClipFormatError",
    "ClipMeta",
    "HandFrame",
    "Intrinsics",
    "write_clip",
]
