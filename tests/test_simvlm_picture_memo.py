"""The simulated VLM's per-picture shortcuts change no judgement: the boxed connected components
match OpenCV's whole-picture labelling, the LUT classifier matches per-pixel NumPy indexing, and
the memo returns what judge_contact returns."""

from __future__ import annotations

import threading

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoloc_jax.simvlm.perception import (
    PerceptionParams,
    _components,
    _hue_luts,
    classify_pixels,
    judge_contact,
)
from egoloc_jax.simvlm.picture_memo import PictureMemo
from egoloc_jax.simvlm.scenes import draw_hand_scene


def _blobs(seed: int, h: int, w: int, count: int, speckle: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    mask = np.zeros((h, w), np.uint8)
    for _ in range(count):
        centre = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        cv2.circle(mask, centre, int(rng.integers(1, 15)), 1, -1)
    mask |= (rng.random((h, w)) < speckle).astype(np.uint8)
    return mask


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    h=st.integers(1, 120),
    w=st.integers(1, 120),
    count=st.integers(0, 6),
    speckle=st.sampled_from([0.0, 0.01, 0.05]),
)
def test_boxed_components_match_whole_picture_labelling(seed, h, w, count, speckle) -> None:
    mask = _blobs(seed, h, w, count, speckle)
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    n_box, labels_box, stats_box, centroids_box = _components(mask)
    assert n_box == n
    # Label order decides ties between equally good components, so it must match too.
    np.testing.assert_array_equal(labels_box, labels)
    np.testing.assert_array_equal(stats_box[1:], stats[1:])
    np.testing.assert_array_equal(centroids_box[1:], centroids[1:])  # bit for bit


def _classify_reference(image_bgr: np.ndarray, p: PerceptionParams):
    hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV_FULL)
    hue, sat, val = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    skin_lut, object_lut = _hue_luts(p)
    skin = (
        skin_lut[hue]
        & (sat >= round(p.skin_sat_min * 255))
        & (sat <= round(p.skin_sat_max * 255))
        & (val >= round(p.skin_val_min * 255))
    )
    saturated = (sat >= round(p.object_sat_min * 255)) & (val >= round(p.object_val_min * 255))
    return skin, np.where(saturated, object_lut[hue], np.int8(-1))


@pytest.mark.parametrize("seed", range(4))
def test_lut_classifier_matches_numpy_indexing(seed) -> None:
    rng = np.random.default_rng(seed)
    noise = rng.integers(0, 256, (61, 83, 3), dtype=np.uint8)
    scene = cv2.cvtColor(draw_hand_scene(4 * seed, seed=seed), cv2.COLOR_RGB2BGR)
    for image, params in ((noise, PerceptionParams()), (scene, PerceptionParams(skin_sat_max=0.7))):
        skin, objects = classify_pixels(image, params)
        skin_ref, objects_ref = _classify_reference(image, params)
        assert skin.dtype == bool and objects.dtype == np.int8
        np.testing.assert_array_equal(skin, skin_ref)
        np.testing.assert_array_equal(objects, objects_ref)


def _scenes() -> list[np.ndarray]:
    return [cv2.cvtColor(draw_hand_scene(gap, seed=gap), cv2.COLOR_RGB2BGR) for gap in (0, 8, 30)]


def test_memo_returns_the_judgement_and_counts_hits() -> None:
    memo = PictureMemo()
    pictures = _scenes()
    first = [memo.judge(p) for p in pictures]
    assert first == [judge_contact(p) for p in pictures]
    assert (memo.hits, memo.misses) == (0, 3)
    # A copy has the same pixels, so it is a hit; other parameters are another entry.
    assert memo.judge(pictures[1].copy()) is first[1]
    assert memo.hits == 1
    other = PerceptionParams(touch_radius_px=9.0)
    assert memo.judge(pictures[1], other) == judge_contact(pictures[1], other)
    assert memo.misses == 4
    # A non-contiguous view of the same pixels is the same picture.
    strided = np.ascontiguousarray(pictures[0][:, ::-1])[:, ::-1]
    assert memo.judge(strided) is first[0]


def test_memo_is_bounded_least_recently_used() -> None:
    memo = PictureMemo(max_entries=2)
    a, b, c = _scenes()
    memo.judge(a)
    memo.judge(b)
    memo.judge(a)  # a is now the most recent
    memo.judge(c)  # evicts b
    assert len(memo) == 2
    misses = memo.misses
    memo.judge(a)
    assert memo.misses == misses
    memo.judge(b)
    assert memo.misses == misses + 1
    with pytest.raises(ValueError, match="max_entries"):
        PictureMemo(max_entries=0)


def test_memo_shared_between_threads_gives_every_thread_the_judgement() -> None:
    memo = PictureMemo()
    pictures = _scenes()
    expected = [judge_contact(p) for p in pictures]
    got: list[list] = []

    def work() -> None:
        got.append([memo.judge(p) for p in pictures * 3])

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(g == expected * 3 for g in got)
    assert memo.hits + memo.misses == 4 * 9
