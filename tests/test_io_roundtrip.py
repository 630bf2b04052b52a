"""The clip format round-trips: write_clip -> open_clip gives the clip back."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import pytest

from egoloc_jax.io import (
    Annotations,
    Clip,
    ClipFormatError,
    ClipMeta,
    HandFrame,
    Intrinsics,
    iter_corpus,
    open_clip,
    validate_clip,
    write_clip,
)

T, H, W = 5, 24, 32


def make_clip(
    name: str = "clip", *, seed: int = 0, depth: bool = True, smooth: bool = False
) -> Clip:
    rng = np.random.default_rng(seed)
    if smooth:
        # JPEG is lossy: compare smooth images within a tolerance, not noise.
        yy, xx = np.mgrid[0:H, 0:W]
        base = np.stack([xx * 4 + 20, yy * 5 + 30, (xx + yy) * 2 + 40], axis=-1)
        rgb = np.stack([base + 10 * t for t in range(T)]).astype(np.uint8)
    else:
        rgb = rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8)
    d = rng.uniform(0.2, 5.0, (T, H, W)).astype(np.float32) if depth else None
    if d is not None:
        d[:, 0, :3] = 0.0  # holes: no reading
    meta = ClipMeta(
        fps=5.0,
        width=W,
        height=H,
        num_frames=T,
        intrinsics=Intrinsics(40.0, 41.0, 15.5, 11.5),
        depth_unit_m=0.001 if depth else None,
    )
    hands = tuple(
        HandFrame(
            t=t,
            wrist=None if t == 2 else (3.0 + t, 4.5),
            bbox=(1.0, 2.0, 20.0, 22.0),
            thumb_tip=(5.0, 6.0),
            index_tip=None,
            score=0.9,
        )
        for t in range(T)
    )
    return Clip(name, meta, rgb, d, hands, Annotations((1,), (3,)))


def test_round_trip_png_rgb_is_exact_and_depth_to_the_mm(tmp_path: Path) -> None:
    clip = make_clip()
    write_clip(clip, tmp_path / "c", rgb_format="png")
    reader = open_clip(tmp_path / "c")
    assert reader.name == "c" and reader.num_frames == T
    assert reader.has_depth and reader.has_hands and reader.rgb_source == "frames"
    assert reader.meta == clip.meta
    loaded = reader.load()
    np.testing.assert_array_equal(loaded.rgb, clip.rgb)
    assert loaded.depth is not None and loaded.depth.dtype == np.float32
    assert np.abs(loaded.depth - clip.depth).max() <= 0.0005 + 1e-6
    assert (loaded.depth[:, 0, :3] == 0).all()
    assert loaded.hands == clip.hands
    assert loaded.annotations is None  # ground truth only through read_annotations
    assert reader.read_annotations() == clip.annotations
    np.testing.assert_array_equal(reader.read_rgb(3), clip.rgb[3])
    np.testing.assert_array_equal(reader.read_depth(4), loaded.depth[4])
    assert validate_clip(tmp_path / "c") == []


def test_round_trip_jpeg_within_tolerance(tmp_path: Path) -> None:
    clip = make_clip(smooth=True)
    write_clip(clip, tmp_path / "c", jpeg_quality=95)
    reader = open_clip(tmp_path / "c")
    rgb = reader.rgb_frames()
    assert rgb.shape == (T, H, W, 3) and rgb.dtype == np.uint8
    err = np.abs(rgb.astype(int) - clip.rgb.astype(int))
    assert err.mean() < 3.0 and err.max() < 40


def test_indices_and_passed_pool(tmp_path: Path) -> None:
    clip = make_clip()
    write_clip(clip, tmp_path / "c", rgb_format="png")
    with ThreadPoolExecutor(3) as pool:
        reader = open_clip(tmp_path / "c", pool=pool)
        np.testing.assert_array_equal(reader.rgb_frames([4, 0, 4]), clip.rgb[[4, 0, 4]])
        depth = reader.depth_stack([2, 1])
        buf = np.zeros((2, H, W), np.float32)
        assert reader.depth_stack([2, 1], out=buf) is buf
        rgb_buf = np.zeros((T, H, W, 3), np.uint8)
        np.testing.assert_array_equal(reader.rgb_frames(out=rgb_buf), clip.rgb)
    assert depth.shape == (2, H, W)
    np.testing.assert_allclose(depth, clip.depth[[2, 1]], atol=0.0005 + 1e-6)
    np.testing.assert_array_equal(buf, depth)
    reader = open_clip(tmp_path / "c")  # the shared pool from here on
    with pytest.raises(ValueError, match="out must be"):
        reader.depth_stack([1], out=buf)
    with pytest.raises(IndexError):
        reader.read_rgb(T)


def _write_mp4(path: Path, rgb: np.ndarray, fps: float) -> None:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (W, H))
    assert writer.isOpened()
    for frame in rgb:
        writer.write(np.ascontiguousarray(frame[:, :, ::-1]))
    writer.release()


def test_mp4_reading_random_access(tmp_path: Path) -> None:
    # Each frame shows a bright bar at a column equal to its index, so a wrong seek shows.
    n = 40
    rgb = np.full((n, H, W, 3), 30, np.uint8)
    for t in range(n):
        rgb[t, :, (t % (W - 4)) : (t % (W - 4)) + 4] = 230
    clip_dir = tmp_path / "v"
    clip_dir.mkdir()
    _write_mp4(clip_dir / "rgb.mp4", rgb, 30.0)
    meta = ClipMeta(
        fps=30.0,
        width=W,
        height=H,
        num_frames=n,
        intrinsics=Intrinsics(30.0, 30.0, 15.5, 11.5),
        depth_unit_m=None,
        intrinsics_guessed=True,
    )
    from egoloc_jax.io.writer import write_json_atomic

    write_json_atomic(clip_dir / "meta.json", meta.to_json())
    reader = open_clip(clip_dir)
    assert reader.rgb_source == "mp4" and not reader.has_depth
    assert reader.meta.intrinsics_guessed

    def bar(frame: np.ndarray) -> int:
        return int(np.argmax(frame[:, :, 1].mean(0) > 128))

    for t in [35, 3, 20, 0, 39, 21, 5]:
        assert bar(reader.read_rgb(t)) == t % (W - 4)
    frames = reader.rgb_frames([10, 2, 30])
    assert [bar(f) for f in frames] == [10, 2, 30 % (W - 4)]
    assert np.abs(reader.rgb_frames().astype(int) - rgb.astype(int)).mean() < 8
    assert validate_clip(clip_dir) == []
    reader.close()


def test_mp4_written_by_write_clip(tmp_path: Path) -> None:
    clip = make_clip(smooth=True, depth=False)
    write_clip(clip, tmp_path / "m", rgb_format="mp4")
    reader = open_clip(tmp_path / "m")
    assert reader.rgb_source == "mp4"
    assert np.abs(reader.rgb_frames().astype(int) - clip.rgb.astype(int)).mean() < 8
    assert validate_clip(tmp_path / "m") == []


def test_rgb_only_clip(tmp_path: Path) -> None:
    clip = make_clip(depth=False)
    write_clip(clip, tmp_path / "r")
    reader = open_clip(tmp_path / "r")
    assert not reader.has_depth and reader.depth_source is None
    assert reader.meta.depth_unit_m is None
    assert reader.load().depth is None
    with pytest.raises(ClipFormatError) as exc:
        reader.read_depth(0)
    assert exc.value.file == "r/depth"
    assert validate_clip(tmp_path / "r") == []


def test_hands_as_bare_list(tmp_path: Path) -> None:
    import json

    clip = make_clip()
    write_clip(clip, tmp_path / "c")
    (tmp_path / "c" / "hands.json").write_text(json.dumps([h.to_json() for h in clip.hands]))
    assert open_clip(tmp_path / "c").hands() == clip.hands


def test_open_clip_names_file_and_field(tmp_path: Path) -> None:
    write_clip(make_clip(), tmp_path / "corpus" / "c")
    (tmp_path / "corpus" / "c" / "depth" / "000002.png").unlink()
    with pytest.raises(ClipFormatError) as exc:
        open_clip(tmp_path / "corpus" / "c")
    assert exc.value.file == "c/depth" and exc.value.field == "num_frames"
    assert "000002" in exc.value.message


def test_iter_corpus_is_sorted_lazy_and_never_raises(tmp_path: Path) -> None:
    corpus = tmp_path / "corpus"
    for name in ["b", "a"]:
        write_clip(make_clip(name), corpus / name)
    (corpus / "c_no_meta" / "rgb").mkdir(parents=True)  # looks like a clip: reported
    (corpus / "notes").mkdir()  # not a clip: skipped
    (corpus / "a" / "meta.json").write_text("{broken")
    entries = list(iter_corpus(corpus))
    assert [e.name for e in entries] == ["a", "b", "c_no_meta"]
    assert [e.ok for e in entries] == [False, True, False]
    assert isinstance(entries[0].error, ClipFormatError)
    assert entries[0].error.file == "a/meta.json"
    assert entries[2].error.file == "c_no_meta/meta.json"
    gen = iter_corpus(corpus)
    assert next(gen).name == "a"  # a generator: later clips are not opened yet


def test_a_clip_folder_is_a_corpus_of_one(tmp_path: Path) -> None:
    write_clip(make_clip(), tmp_path / "solo")
    entries = list(iter_corpus(tmp_path / "solo"))
    assert [(e.name, e.ok) for e in entries] == [("solo", True)]
    assert entries[0].reader is not None and entries[0].reader.rel == "solo"
    with pytest.raises(ClipFormatError):
        list(iter_corpus(tmp_path / "missing"))
    (tmp_path / "solo" / "meta.json").unlink()
    entries = list(iter_corpus(tmp_path / "solo"))
    assert [(e.name, e.ok) for e in entries] == [("solo", False)]
    assert isinstance(entries[0].error, ClipFormatError)
    assert entries[0].error.file == "solo/meta.json"


def test_frame_cache_keeps_to_its_budget() -> None:
    from egoloc_jax.io.video import FrameCache

    frame = np.zeros((10, 10, 3), np.uint8)  # 300 bytes
    cache = FrameCache(1000)
    for t in range(5):
        cache.put(("v", t), frame.copy())
    assert cache.nbytes <= 1000
    assert cache.get(("v", 0)) is None and cache.get(("v", 4)) is not None  # oldest dropped
    hit = cache.get(("v", 4))
    assert hit is not None and not hit.flags.writeable
    cache.drop("v")
    assert cache.nbytes == 0


def _decode_in_child(path: str) -> int:
    return int(open_clip(path).depth_stack().shape[0])


def test_decode_pool_works_in_a_forked_child(tmp_path: Path) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    write_clip(make_clip(), tmp_path / "c")
    open_clip(tmp_path / "c").depth_stack()  # the parent's pool exists before the fork
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(1, mp_context=ctx) as procs:
        assert procs.submit(_decode_in_child, str(tmp_path / "c")).result(timeout=60) == T
