"""Every validation error is caught and named with its file and field, and `egoloc validate`
reports them without crashing."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Callable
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
    open_clip,
    validate_clip,
    write_clip,
)

T, H, W = 5, 24, 32


def make_clip(seed: int = 0) -> Clip:
    rng = np.random.default_rng(seed)
    meta = ClipMeta(
        fps=5.0, width=W, height=H, num_frames=T, intrinsics=Intrinsics(40.0, 40.0, 15.5, 11.5)
    )
    return Clip(
        "c",
        meta,
        rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8),
        rng.uniform(0.3, 4.0, (T, H, W)).astype(np.float32),
        tuple(HandFrame(t=t, wrist=(10.0, 12.0), score=1.0) for t in range(T)),
        Annotations((1,), (3,)),
    )


def _truncate(path: Path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def _edit_json(path: Path, fn: Callable[[dict], None]) -> None:
    obj = json.loads(path.read_text())
    fn(obj)
    path.write_text(json.dumps(obj))


def _bad_meta_fields(clip: Path) -> None:
    def edit(m: dict) -> None:
        m.update(fps=-1, width="32", depth_unit_m=0, format="egoloc-clip/9")
        m["intrinsics"]["fx"] = "forty"
        del m["intrinsics"]["cy"]

    _edit_json(clip / "meta.json", edit)


def _bad_hands(clip: Path) -> None:
    def edit(h: dict) -> None:
        h["frames"][1]["t"] = 7
        h["frames"][2]["wrist"] = [5000.0, 3.0]
        h["frames"][3]["bbox"] = [10.0, 10.0, 2.0, 12.0]
        del h["frames"][4]

    _edit_json(clip / "hands.json", edit)


def _flip_middle(path: Path) -> None:
    # The container stays whole (chunks run to IEND) but the compressed data and its CRC break.
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 16] = bytes(b ^ 0xFF for b in data[mid : mid + 16])
    path.write_bytes(bytes(data))


def _gap(clip: Path) -> None:
    (clip / "rgb" / "000002.jpg").rename(clip / "rgb" / "000007.jpg")


# name -> (how to break a valid clip, [(file, field) every reported problem must include])
BREAKS = {
    "truncated_png": (
        lambda c: _truncate(c / "depth" / "000002.png"),
        [("truncated_png/depth/000002.png", "image")],
    ),
    "png_without_iend": (
        lambda c: _truncate(c / "depth" / "000001.png", keep=(1 - 12 / 3000)),
        [("png_without_iend/depth/000001.png", "image")],
    ),
    "truncated_jpeg": (
        lambda c: _truncate(c / "rgb" / "000001.jpg"),
        [("truncated_jpeg/rgb/000001.jpg", "image")],
    ),
    "corrupt_png": (
        lambda c: (c / "depth" / "000003.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 50),
        [("corrupt_png/depth/000003.png", "image")],
    ),
    "corrupt_png_data": (
        lambda c: _flip_middle(c / "depth" / "000003.png"),
        [("corrupt_png_data/depth/000003.png", "image")],
    ),
    "missing_frame": (
        lambda c: (c / "rgb" / "000003.jpg").unlink(),
        [("missing_frame/rgb", "num_frames")],
    ),
    "extra_frame": (
        lambda c: (c / "depth" / "000005.png").write_bytes(
            (c / "depth" / "000000.png").read_bytes()
        ),
        [("extra_frame/depth", "num_frames")],
    ),
    "gap": (_gap, [("gap/rgb", "num_frames")]),
    "broken_meta": (
        lambda c: (c / "meta.json").write_text('{"format": "egoloc-clip/1", "fps": '),
        [("broken_meta/meta.json", "json")],
    ),
    "missing_meta": (lambda c: (c / "meta.json").unlink(), [("missing_meta/meta.json", None)]),
    "bad_meta_fields": (
        _bad_meta_fields,
        [
            ("bad_meta_fields/meta.json", "format"),
            ("bad_meta_fields/meta.json", "fps"),
            ("bad_meta_fields/meta.json", "width"),
            ("bad_meta_fields/meta.json", "depth_unit_m"),
            ("bad_meta_fields/meta.json", "intrinsics.fx"),
            ("bad_meta_fields/meta.json", "intrinsics.cy"),
        ],
    ),
    "uint8_depth": (
        lambda c: cv2.imwrite(str(c / "depth" / "000001.png"), np.zeros((H, W), np.uint8)),
        [("uint8_depth/depth/000001.png", "dtype")],
    ),
    "colour_depth": (
        lambda c: cv2.imwrite(str(c / "depth" / "000004.png"), np.zeros((H, W, 3), np.uint16)),
        [("colour_depth/depth/000004.png", "channels")],
    ),
    "wrong_size_depth": (
        lambda c: cv2.imwrite(str(c / "depth" / "000000.png"), np.zeros((12, 16), np.uint16)),
        [("wrong_size_depth/depth/000000.png", "size")],
    ),
    "nan_hands": (
        lambda c: (c / "hands.json").write_text(
            (c / "hands.json").read_text().replace("10.0", "NaN", 1)
        ),
        [("nan_hands/hands.json", "json")],
    ),
    "bad_hands": (
        _bad_hands,
        [
            ("bad_hands/hands.json", "frames"),
            ("bad_hands/hands.json", "frames[1].t"),
            ("bad_hands/hands.json", "frames[2].wrist"),
            ("bad_hands/hands.json", "frames[3].bbox"),
        ],
    ),
    "bad_annotations": (
        lambda c: (c / "annotations.json").write_text(
            json.dumps({"contact": [3, 1, 1], "separation": [2, 7, -1]})
        ),
        [
            ("bad_annotations/annotations.json", "contact[1]"),
            ("bad_annotations/annotations.json", "contact[2]"),
            ("bad_annotations/annotations.json", "separation[1]"),
            ("bad_annotations/annotations.json", "separation[2]"),
        ],
    ),
    "infinite_annotations": (
        lambda c: (c / "annotations.json").write_text('{"contact": [1e999], "separation": []}'),
        [("infinite_annotations/annotations.json", "json")],
    ),
    "rgb_both": (
        lambda c: (c / "rgb.mp4").write_bytes(b""),
        [("rgb_both/rgb.mp4", None)],
    ),
}


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("corpus")
    write_clip(make_clip(), root / "good")
    for name, (breaker, _) in BREAKS.items():
        write_clip(make_clip(), root / name)
        breaker(root / name)
    (root / "no_meta_but_rgb" / "rgb").mkdir(parents=True)
    return root


def test_valid_clip_has_no_problems(corpus: Path) -> None:
    assert validate_clip(corpus / "good") == []


@pytest.mark.parametrize("name", sorted(BREAKS))
def test_every_break_is_named(corpus: Path, name: str) -> None:
    problems = validate_clip(corpus / name)
    assert all(isinstance(p, ClipFormatError) for p in problems)
    found = {(p.file, p.field) for p in problems}
    for expected in BREAKS[name][1]:
        assert expected in found, f"{expected} not in {found}"
    # Only the broken clip's own files are blamed.
    assert all(p.file.startswith(f"{name}/") for p in problems)


def test_truncated_and_missing_break_open_or_read(corpus: Path) -> None:
    with pytest.raises(ClipFormatError, match="missing_frame/rgb: num_frames"):
        open_clip(corpus / "missing_frame")
    reader = open_clip(corpus / "truncated_png")
    with pytest.raises(ClipFormatError, match=re.escape("truncated_png/depth/000002.png: image")):
        reader.depth_stack()
    with pytest.raises(ClipFormatError, match=re.escape("nan_hands/hands.json: json")):
        open_clip(corpus / "nan_hands").hands()
    with pytest.raises(ClipFormatError, match="contact"):
        open_clip(corpus / "bad_annotations").read_annotations()


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "egoloc_jax", *args], capture_output=True, text=True, timeout=120
    )


def test_cli_names_every_problem_and_fails_without_traceback(corpus: Path) -> None:
    out = _cli("validate", str(corpus))
    assert out.returncode == 1
    assert "Traceback" not in out.stderr + out.stdout
    lines = out.stdout.splitlines()
    assert "OK  good" in lines
    for name, (_, expected) in BREAKS.items():
        assert f"FAIL {name}" in lines
        for file, field in expected:
            assert any(
                line.startswith(f"    {file}: {field}" if field else f"    {file}: ")
                for line in lines
            ), (file, field)
    assert "FAIL no_meta_but_rgb" in lines
    assert lines[-1] == f"{len(BREAKS) + 2} clip(s): 1 ok, {len(BREAKS) + 1} failed"


def test_cli_json_and_exit_zero_on_valid_corpus(tmp_path: Path, corpus: Path) -> None:
    out = _cli("validate", "--json", str(corpus))
    assert out.returncode == 1
    records = [json.loads(line) for line in out.stdout.splitlines()]
    by_clip = {r["clip"]: r for r in records if "clip" in r}
    assert by_clip["good"]["ok"] and not by_clip["truncated_png"]["ok"]
    assert by_clip["truncated_png"]["problems"][0]["file"] == "truncated_png/depth/000002.png"
    assert records[-1]["summary"]["failed"] == len(BREAKS) + 1

    good = tmp_path / "good_corpus"
    write_clip(make_clip(1), good / "x")
    write_clip(make_clip(2), good / "y")
    out = _cli("validate", str(good))
    assert out.returncode == 0, out.stdout
    assert out.stdout.splitlines() == ["OK  x", "OK  y", "2 clip(s): 2 ok, 0 failed"]
    assert _cli("validate", str(tmp_path / "nowhere")).returncode == 2
