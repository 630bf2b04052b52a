"""The discriminator's image: left = crop of the first frame, right = crop of the last."""

from __future__ import annotations

import numpy as np
import pytest

from egoloc_jax.io.types import HandFrame
from egoloc_jax.visual import (
    CROP_HEIGHT,
    CROP_MAX_WIDTH,
    compose_pair,
    crop,
    decode_jpeg,
    discriminator_images,
    window_frames,
)
from egoloc_jax.visual.crops import separator_width

BACKGROUND = (128, 128, 128)


def clip_with_boxes(num_frames: int = 20, width: int = 640, height: int = 480):
    """Grey frames; frame t has a flat box of its own colour, and hands.json-style boxes."""
    rgb = np.empty((num_frames, height, width, 3), np.uint8)
    rgb[:] = BACKGROUND
    hands, colours = [], []
    for t in range(num_frames):
        colour = ((37 * t) % 200 + 40, (91 * t) % 200 + 40, 255 - (53 * t) % 200)
        x0, y0 = 100 + 10 * t, 150
        rgb[t, y0 : y0 + 120, x0 : x0 + 80] = colour
        hands.append(HandFrame(t=t, wrist=(x0, y0), bbox=(x0, y0, x0 + 80, y0 + 120), score=1.0))
        colours.append(colour)
    return rgb, hands, np.array(colours)


def test_left_is_the_first_frames_crop_and_right_the_last():
    rgb, hands, colours = clip_with_boxes()
    window = window_frames(8, 2, len(rgb))
    prompt = discriminator_images(rgb, window, hands, eps_px=0)
    image = decode_jpeg(prompt.images[0].data)
    h, w = image.shape[:2]
    sep = separator_width(h)
    panel = (w - sep) // 2
    assert w == 2 * panel + sep and h == CROP_HEIGHT
    assert (image[:, panel : panel + sep].min(axis=2) > 240).all()  # the white separator
    left, right = image[:, :panel], image[:, panel + sep :]
    # With eps = 0 each panel is the box's flat colour (the boxes share a size, so no padding).
    assert np.abs(left[5:-5, 5:-5].reshape(-1, 3).mean(0) - colours[window.first]).max() < 4
    assert np.abs(right[5:-5, 5:-5].reshape(-1, 3).mean(0) - colours[window.last]).max() < 4
    assert prompt.frames == (window.first, window.last)
    assert (
        prompt.meta["left"]["frame"] == window.first
        and prompt.meta["right"]["frame"] == window.last
    )
    assert prompt.meta["fallback"] is False


def test_epsilon_margin_shows_the_surroundings():
    rgb, hands, colours = clip_with_boxes()
    window = window_frames(8, 2, len(rgb))
    prompt = discriminator_images(rgb, window, hands, eps_px=10)
    assert prompt.meta["left"]["box"] == [100 + 10 * 7 - 10, 140, 100 + 10 * 7 + 90, 280]
    image = decode_jpeg(prompt.images[0].data)
    # The expanded crop's border is the background, its middle the box colour.
    assert np.abs(image[2, 2].astype(int) - BACKGROUND).max() < 6
    mid = image[image.shape[0] // 2, image.shape[1] // 4]
    assert np.abs(mid.astype(int) - colours[window.first]).max() < 6


def test_pair_pads_the_narrower_crop_into_equal_panels():
    a = np.full((100, 50, 3), 200, np.uint8)
    b = np.full((100, 100, 3), 60, np.uint8)
    out = compose_pair(a, b, height=200)
    sep = separator_width(200)
    assert out.shape == (200, 2 * 200 + sep, 3)
    left = out[:, :200]
    # a is 100 px wide at height 200, centred in a 200 px panel: black on both sides.
    assert (
        (left[:, :50] == 0).all() and (left[:, 150:] == 0).all() and (left[:, 50:150] == 200).all()
    )
    assert (out[:, 200 + sep :] == 60).all()


def test_wide_crops_shrink_to_the_width_cap():
    a = np.full((50, 400, 3), 10, np.uint8)
    out = compose_pair(a, a)
    assert out.shape[1] <= CROP_MAX_WIDTH and out.shape[0] < CROP_HEIGHT


def test_missing_boxes_use_the_fallback_and_say_so():
    rgb, hands, _ = clip_with_boxes()
    no_box = [HandFrame(t=h.t, wrist=h.wrist) for h in hands]
    window = window_frames(8, 2, len(rgb))
    prompt = discriminator_images(rgb, window, no_box)
    assert prompt.meta["left"]["source"] == "wrist" and prompt.meta["fallback"] is True
    prompt = discriminator_images(rgb, window, None)
    assert prompt.meta["right"]["source"] == "frame"
    assert prompt.meta["right"]["box"] == [0, 0, 640, 480]


def test_crop_checks_its_box():
    img = np.zeros((10, 10, 3), np.uint8)
    assert crop(img, (2, 3, 5, 9)).shape == (6, 3, 3)
    with pytest.raises(ValueError, match="crop box"):
        crop(img, (2, 3, 11, 9))
    with pytest.raises(ValueError, match="crop box"):
        crop(img, (5, 3, 5, 9))
