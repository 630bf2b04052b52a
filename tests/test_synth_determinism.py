"""Same seed, same bytes: whatever the worker count, and clip by clip."""

import hashlib

import numpy as np

from egoloc_jax.synth import generate_clip, write_corpus

SIZE = (96, 64)


def _digest(root):
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def test_generate_clip_is_a_pure_function_of_its_arguments():
    a, ga = generate_clip("desktil", 5, 11, size=SIZE)
    b, gb = generate_clip("desktil", 5, 11, size=SIZE)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(ga.masks, gb.masks)
    np.testing.assert_array_equal(ga.poses, gb.poses)
    assert a.hands == b.hands and a.annotations == b.annotations
    assert ga.info == gb.info
    c, _ = generate_clip("desktil", 6, 11, size=SIZE)
    d, _ = generate_clip("desktil", 5, 12, size=SIZE)
    assert not np.array_equal(a.rgb, c.rgb) and not np.array_equal(a.rgb, d.rgb)


def test_corpus_bytes_do_not_depend_on_workers(tmp_path):
    one = write_corpus(
        tmp_path / "w1", preset="desktil", clips=3, seed=4, size=SIZE, workers=1, progress=False
    )
    two = write_corpus(
        tmp_path / "w2", preset="desktil", clips=3, seed=4, size=SIZE, workers=2, progress=False
    )
    assert (
        [p.name for p in one]
        == [p.name for p in two]
        == ["desktil_00000", "desktil_00001", "desktil_00002"]
    )
    d1, d2 = _digest(tmp_path / "w1"), _digest(tmp_path / "w2")
    assert d1 == d2
    assert "desktil_00000/gt/masks.npz" in d1 and "desktil_00000/depth/000029.png" in d1


def test_a_shard_writes_the_same_clips_as_the_whole(tmp_path):
    write_corpus(
        tmp_path / "all", preset="desktil", clips=2, seed=9, size=SIZE, workers=1, progress=False
    )
    write_corpus(
        tmp_path / "part",
        preset="desktil",
        clips=1,
        seed=9,
        size=SIZE,
        workers=1,
        progress=False,
        start=1,
    )
    a = _digest(tmp_path / "all" / "desktil_00001")
    b = _digest(tmp_path / "part" / "desktil_00001")
    assert a == b
