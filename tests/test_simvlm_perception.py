"""The simulated VLM's eyes: skin and object pixels, and contact judged from them alone."""

from __future__ import annotations

import base64

import cv2
import numpy as np
import pytest

from egoloc_jax.simvlm.images import decode_data_url, split_grid, split_pair
from egoloc_jax.simvlm.perception import (
    OBJECT_NAMES,
    PerceptionParams,
    classify_pixels,
    judge_contact,
)
from egoloc_jax.simvlm.scenes import compose_grid, compose_pair, draw_hand_scene, encode_data_url
from egoloc_jax.synth import palette


def seen(rgb: np.ndarray, quality: int = 85):
    """Judge a picture after a JPEG round trip, the way the server receives it."""
    return judge_contact(decode_data_url(encode_data_url(rgb, quality=quality)))


CASES = [((320, 240), k) for k in range(len(palette.OBJECT_COLOURS))]
CASES += [((160, 120), 0), ((640, 480), 3)]


@pytest.mark.parametrize(("size", "object_index"), CASES)
def test_fingers_closed_on_box_is_contact_and_a_gap_is_not(size, object_index) -> None:
    w, h = size
    touching = seen(draw_hand_scene(0, width=w, height=h, object_index=object_index, seed=1))
    assert touching.in_contact and touching.hand_visible and touching.object_visible
    assert touching.object_name == OBJECT_NAMES[object_index]
    for gap in (6, 12, 30):
        apart = seen(draw_hand_scene(gap, width=w, height=h, object_index=object_index, seed=2))
        assert not apart.in_contact, gap
    # Nearer is closer to contact: the localizer's fallback ranks tiles by this.
    near = seen(draw_hand_scene(8, width=w, height=h, object_index=object_index, seed=3))
    far = seen(draw_hand_scene(30, width=w, height=h, object_index=object_index, seed=3))
    assert far.score < near.score < 0.5 <= touching.score


@pytest.mark.parametrize("shade", [0.45, 0.7, 1.0])
def test_contact_is_tolerant_of_shading_noise_and_jpeg(shade) -> None:
    for seed in range(3):
        rgb = draw_hand_scene(0, shade=shade, noise=8.0, seed=seed)
        assert seen(rgb, quality=60).in_contact
        assert not seen(
            draw_hand_scene(10, shade=shade, noise=8.0, seed=seed), quality=60
        ).in_contact


def test_a_hand_in_front_of_an_object_looks_like_contact() -> None:
    # The 2D mistake a VLM makes, kept on purpose: no depth is used.
    assert seen(draw_hand_scene(0, in_front=True)).in_contact


def test_no_hand_or_no_object() -> None:
    desk = np.empty((240, 320, 3), np.uint8)
    desk[:] = palette.DESK
    state = seen(desk)
    assert not state.hand_visible and not state.in_contact and state.score == 0.0
    only_box = desk.copy()
    cv2.rectangle(only_box, (100, 100), (150, 150), palette.OBJECT_COLOURS[1], -1)
    state = seen(only_box)
    assert state.object_visible and not state.hand_visible and not state.in_contact


def test_pixel_classes_follow_the_palette() -> None:
    colours = [palette.SKIN, palette.DESK, palette.WALL, palette.SHELF, palette.FLOOR]
    colours += list(palette.OBJECT_COLOURS)
    for shade in (0.5, 0.8, 1.0):
        patch = np.array([[[round(c * shade) for c in rgb] for rgb in colours]], np.uint8)
        skin, objects = classify_pixels(cv2.cvtColor(patch, cv2.COLOR_RGB2BGR))
        assert skin[0].tolist() == [True] + [False] * (len(colours) - 1), shade
        assert objects[0, :5].tolist() == [-1] * 5
        assert objects[0, 5:].tolist() == list(range(len(palette.OBJECT_COLOURS)))


def test_grid_tiles_and_pair_halves_are_cut_where_the_layout_says() -> None:
    tiles = [draw_hand_scene(g, seed=k) for k, g in enumerate((20, 10, 0, 0, 0, 0))]
    grid = decode_data_url(encode_data_url(compose_grid(tiles, 2, 3)))
    states = [judge_contact(t) for t in split_grid(grid, 2, 3)]
    assert [s.in_contact for s in states] == [False, False, True, True, True, True]

    pair = decode_data_url(encode_data_url(compose_pair(draw_hand_scene(10), draw_hand_scene(0))))
    left, right = split_pair(pair)
    assert not judge_contact(left).in_contact and judge_contact(right).in_contact
    # An uneven pair joined by a white bar still splits at the bar.
    narrow = draw_hand_scene(0)[:, 40:]
    uneven = compose_pair(draw_hand_scene(10), narrow)
    left, right = split_pair(cv2.cvtColor(uneven, cv2.COLOR_RGB2BGR))
    assert left.shape[1] == 320 and right.shape[1] == narrow.shape[1]


def test_decode_rejects_what_is_not_an_inline_image() -> None:
    from egoloc_jax.simvlm.images import ImageDecodeError

    with pytest.raises(ImageDecodeError, match="data URLs"):
        decode_data_url("https://example.invalid/a.jpg")
    with pytest.raises(ImageDecodeError, match="does not decode"):
        decode_data_url("data:image/jpeg;base64," + base64.b64encode(b"not a jpeg").decode())
    with pytest.raises(ImageDecodeError, match="unsupported"):
        decode_data_url("data:text/plain;base64,aGVsbG8=")


def _aliasing(masks: np.ndarray, in_contact: np.ndarray) -> np.ndarray:
    """Frames whose 2D picture contradicts the 3D truth: hand and object adjacent in the image
    (within 2 px, by the ground-truth masks) without contact, or contact with no adjacency."""
    out = np.zeros(len(in_contact), bool)
    for t, m in enumerate(masks):
        hand, obj = m == 1, m >= 2
        adjacent = False
        if hand.any() and obj.any():
            dist = cv2.distanceTransform((~obj).astype(np.uint8), cv2.DIST_L2, 3)
            adjacent = bool(dist[hand].min() <= 2.0)
        out[t] = adjacent != bool(in_contact[t])
    return out


def test_agrees_with_ground_truth_on_synthetic_frames() -> None:
    synth = pytest.importorskip("egoloc_jax.synth")
    if not hasattr(synth, "generate_clip"):
        pytest.skip("the synthetic world does not expose generate_clip yet")
    agree, frames = 0, 0
    for index in (0, 1):
        clip, gt = synth.generate_clip("desktil", index, 0)
        alias = _aliasing(gt.masks, gt.in_contact)
        good = np.nonzero(~alias)[0]
        for t in good:
            state = judge_contact(decode_data_url(encode_data_url(clip.rgb[t])))
            agree += state.in_contact == bool(gt.in_contact[t])
            frames += 1
        # The same frames as tiles of 2 x 2 grids, cut where the layout line says.
        for start in range(0, len(good) - 3, 4):
            ts = good[start : start + 4]
            grid = decode_data_url(encode_data_url(compose_grid([clip.rgb[t] for t in ts], 2, 2)))
            for t, tile in zip(ts, split_grid(grid, 2, 2), strict=True):
                agree += judge_contact(tile).in_contact == bool(gt.in_contact[t])
                frames += 1
        assert gt.in_contact[~alias].any() and not gt.in_contact[~alias].all()
    assert frames >= 20
    assert agree / frames >= 0.9


def test_an_object_cut_by_the_picture_edge_needs_a_grip_not_a_long_touch() -> None:
    # A crop's edge cuts a tall object: only a sliver of its outline is visible, and skin along a
    # quarter of its side would be "a long stretch of the outline" without the hidden part.
    img = np.empty((240, 320, 3), np.uint8)
    img[:] = palette.DESK
    img[60:180, 0:6] = palette.OBJECT_COLOURS[0]
    img[40:95, 6:90] = palette.SKIN
    bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    fooled = judge_contact(bgr, PerceptionParams(cut_objects_need_grip=False))
    assert fooled.in_contact  # the share of the visible outline alone overstates the touch
    judged = judge_contact(bgr)
    assert judged.hand_visible and judged.object_visible and not judged.in_contact
    # An object inside the picture still counts a long touch along its side as contact.
    whole = np.empty_like(img)
    whole[:] = palette.DESK
    whole[60:180, 20:26] = palette.OBJECT_COLOURS[0]
    whole[40:180, 26:90] = palette.SKIN
    assert judge_contact(cv2.cvtColor(whole, cv2.COLOR_RGB2BGR)).in_contact


def test_objects_seen_and_touched_are_named() -> None:
    touch = seen(draw_hand_scene(0, seed=2))
    apart = seen(draw_hand_scene(12, seed=1))
    assert touch.objects_touched == ("red",) and touch.objects_seen == ("red",)
    assert apart.objects_touched == () and apart.objects_seen == ("red",)
