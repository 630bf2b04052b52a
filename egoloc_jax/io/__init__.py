"""The clip format, version 1: types, reader, writer and validation (DESIGN.md section 3)."""

from egoloc_jax.io.corpus import CorpusEntry, clip_dirs, iter_corpus, write_packed_index
from egoloc_jax.io.pack import PackedDepthState, pack_clip, packed_depth_state
from egoloc_jax.io.reader import ClipReader, StalePackWarning, open_clip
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
from egoloc_jax.io.validate import validate_clip
from egoloc_jax.io.video import VideoFrames, decode_pool
from egoloc_jax.io.writer import write_clip

__all__ = [
    "CLIP_FORMAT",
    "HANDS_FORMAT",
    "Annotations",
    "Clip",
    "ClipFormatError",
    "ClipMeta",
    "ClipReader",
    "CorpusEntry",
    "HandFrame",
    "Intrinsics",
    "PackedDepthState",
    "StalePackWarning",
    "VideoFrames",
    "clip_dirs",
    "decode_pool",
    "iter_corpus",
    "open_clip",
    "pack_clip",
    "packed_depth_state",
    "validate_clip",
    "write_clip",
    "write_packed_index",
]
