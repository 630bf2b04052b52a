"""The packed depth equals the PNG decode, is used transparently, and is ignored when stale."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from egoloc_jax.io import (
    Clip,
    ClipMeta,
    Intrinsics,
    StalePackWarning,
    open_clip,
    pack_clip,
    packed_depth_state,
    validate_clip,
    write_clip,
)

T, H, W = 5, 24, 32


def make_clip(seed: int = 0, *, depth: bool = True) -> Clip:
    rng = np.random.default_rng(seed)
    meta = ClipMeta(
        fps=5.0,
        width=W,
        height=H,
        num_frames=T,
        intrinsics=Intrinsics(40.0, 40.0, 15.5, 11.5),
        depth_unit_m=0.001 if depth else None,
    )
    d = rng.uniform(0.2, 6.0, (T, H, W)).astype(np.float32) if depth else None
    return Clip("c", meta, rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8), d)


def png_depth(clip_dir: Path) -> np.ndarray:
    raw = [
        cv2.imread(str(clip_dir / "depth" / f"{t:06d}.png"), cv2.IMREAD_UNCHANGED) for t in range(T)
    ]
    return np.stack(raw).astype(np.float32) * np.float32(0.001)


def test_pack_round_trip_equals_png_decode(tmp_path: Path) -> None:
    write_clip(make_clip(), tmp_path / "c")
    reader = open_clip(tmp_path / "c")
    assert reader.depth_source == "png"
    from_png = reader.depth_stack()
    status, index = pack_clip(open_clip(tmp_path / "c"))
    assert status == "packed"
    assert index is not None and index["shape"] == [T, H, W] and index["dtype"] == "uint16"
    assert index["depth_unit_m"] == 0.001 and index["file"] == "depth.npy"
    assert sorted(os.listdir(tmp_path / "c" / "packed")) == ["depth.npy", "index.json"]
    mapped = np.load(tmp_path / "c" / "packed" / "depth.npy", mmap_mode="r")
    assert mapped.dtype == np.uint16 and mapped.shape == (T, H, W)

    packed = open_clip(tmp_path / "c")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert packed.depth_source == "packed"
        np.testing.assert_array_equal(packed.depth_stack(), from_png)
        np.testing.assert_array_equal(packed.depth_stack([3, 1]), from_png[[3, 1]])
        np.testing.assert_array_equal(packed.read_depth(2), from_png[2])
    np.testing.assert_array_equal(from_png, png_depth(tmp_path / "c"))
    assert open_clip(tmp_path / "c", use_packed=False).depth_source == "png"
    assert pack_clip(packed)[0] == "fresh"
    assert pack_clip(packed, force=True)[0] == "packed"
    assert validate_clip(tmp_path / "c") == []


def test_stale_pack_is_detected_and_ignored(tmp_path: Path) -> None:
    write_clip(make_clip(), tmp_path / "c")
    pack_clip(open_clip(tmp_path / "c"))
    # Change one depth PNG after packing: the pack must not serve the old values.
    target = tmp_path / "c" / "depth" / "000001.png"
    new = np.full((H, W), 1234, np.uint16)
    assert cv2.imwrite(str(target), new)
    meta = open_clip(tmp_path / "c").meta
    assert packed_depth_state(tmp_path / "c", meta, rel="c").status == "stale"
    reader = open_clip(tmp_path / "c")
    with pytest.warns(StalePackWarning, match="c/packed/depth.npy"):
        depth = reader.depth_stack()
    assert reader.depth_source == "png"
    np.testing.assert_array_equal(depth[1], new.astype(np.float32) * np.float32(0.001))
    # A touch alone (same bytes, new time) also counts: the fingerprint is stat-based.
    pack_clip(open_clip(tmp_path / "c"))
    st = target.stat()
    os.utime(target, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert packed_depth_state(tmp_path / "c", meta, rel="c").status == "stale"
    assert validate_clip(tmp_path / "c") == []  # a stale pack is not a format error


def test_broken_pack_falls_back_and_a_lying_pack_fails_validation(tmp_path: Path) -> None:
    write_clip(make_clip(), tmp_path / "c")
    pack_clip(open_clip(tmp_path / "c"))
    npy = tmp_path / "c" / "packed" / "depth.npy"
    # Same fingerprint, different contents: only a full validation can see it.
    arr = np.load(npy, mmap_mode="r+")
    arr[2, 0, 0] ^= 1
    arr.flush()
    del arr
    problems = validate_clip(tmp_path / "c")
    assert [(p.file, p.field) for p in problems] == [("c/packed/depth.npy", "frame 2")]
    # A truncated array is broken: readers warn and decode the PNGs.
    npy.write_bytes(npy.read_bytes()[:200])
    reader = open_clip(tmp_path / "c")
    with pytest.warns(StalePackWarning, match="broken"):
        np.testing.assert_array_equal(reader.depth_stack(), png_depth(tmp_path / "c"))
    assert any(p.file == "c/packed/depth.npy" for p in validate_clip(tmp_path / "c"))


def test_pack_cli_over_a_corpus(tmp_path: Path) -> None:
    corpus = tmp_path / "corpus"
    write_clip(make_clip(1), corpus / "a")
    write_clip(make_clip(2, depth=False), corpus / "b_rgb_only")
    write_clip(make_clip(3), corpus / "c_bad")
    data = (corpus / "c_bad" / "depth" / "000004.png").read_bytes()
    (corpus / "c_bad" / "depth" / "000004.png").write_bytes(data[: len(data) // 2])

    def pack(*extra: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "egoloc_jax", "pack", str(corpus), *extra],
            capture_output=True,
            text=True,
            timeout=120,
        )

    out = pack()
    assert out.returncode == 1 and "Traceback" not in out.stderr
    lines = out.stdout.splitlines()
    assert "packed a" in lines and "skip   b_rgb_only (no depth)" in lines
    assert any(line.startswith("FAIL c_bad: c_bad/depth/000004.png: image") for line in lines)
    assert not (corpus / "c_bad" / "packed" / "depth.npy").exists()
    assert not list(corpus.glob("*/packed/*.tmp"))
    index = json.loads((corpus / "packed_index.json").read_text())
    assert list(index["clips"]) == ["a"]
    assert index["clips"]["a"]["file"] == "a/packed/depth.npy"
    assert index["clips"]["a"]["shape"] == [T, H, W]
    assert open_clip(corpus / "a").depth_source == "packed"
    again = pack()
    assert "fresh  a" in again.stdout.splitlines()
