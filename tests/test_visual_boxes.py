"""Hand boxes: epsilon expansion, clipping, and the documented fallback rule."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoloc_jax.io.types import HandFrame
from egoloc_jax.visual import WRIST_SQUARE_FRAC, expand_box, hand_box

coord = st.floats(min_value=-500, max_value=2500, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(
    a=coord,
    b=coord,
    c=coord,
    d=coord,
    eps=st.floats(min_value=0, max_value=60, allow_nan=False),
    width=st.integers(min_value=1, max_value=2000),
    height=st.integers(min_value=1, max_value=2000),
)
def test_expanded_box_inside_image_and_contains_clipped_original(a, b, c, d, eps, width, height):
    bx0, bx1 = sorted((a, c))
    by0, by1 = sorted((b, d))
    x0, y0, x1, y1 = expand_box((bx0, by0, bx1, by1), eps, width, height)
    assert all(isinstance(v, int) for v in (x0, y0, x1, y1))
    assert 0 <= x0 < x1 <= width
    assert 0 <= y0 < y1 <= height
    # The original box, clipped to the image, lies inside the result (when that clip is not empty),
    # and so does its eps margin, clipped likewise.
    if bx1 > 0 and bx0 < width:
        assert x0 <= max(bx0 - eps, 0) + 1e-9
        assert x1 >= min(bx1 + eps, width) - 1e-9
    if by1 > 0 and by0 < height:
        assert y0 <= max(by0 - eps, 0) + 1e-9
        assert y1 >= min(by1 + eps, height) - 1e-9


def test_expand_box_known_values():
    assert expand_box((100, 50, 200, 120), 10, 640, 480) == (90, 40, 210, 130)
    # Fractional corners snap outwards, then clip at the borders.
    assert expand_box((3.5, 2.2, 630.1, 475.9), 10, 640, 480) == (0, 0, 640, 480)
    assert expand_box((100.5, 50.5, 100.5, 50.5), 0, 640, 480) == (100, 50, 101, 51)


@pytest.mark.parametrize(
    "box", [(1, 2, 3), (10, 10, 5, 20), (0, 0, math.nan, 5), (0, 0, math.inf, 5)]
)
def test_expand_box_rejects_bad_boxes(box):
    with pytest.raises(ValueError, match="bbox"):
        expand_box(box, 10, 640, 480)


def test_expand_box_rejects_bad_eps_and_size():
    with pytest.raises(ValueError, match="eps_px"):
        expand_box((0, 0, 5, 5), -1, 640, 480)
    with pytest.raises(ValueError, match="image size"):
        expand_box((0, 0, 5, 5), 1, 0, 480)


def test_hand_box_uses_the_source_box_when_present():
    hb = hand_box(HandFrame(t=0, wrist=(5, 5), bbox=(100, 100, 150, 160)), 640, 480, eps_px=10)
    assert hb.source == "bbox" and not hb.fallback
    assert hb.box == (90, 90, 160, 170)


def test_hand_box_wrist_fallback_is_a_square_inside_the_image():
    side = round(WRIST_SQUARE_FRAC * 480)
    hb = hand_box(HandFrame(t=0, wrist=(320, 240)), 640, 480)
    assert hb.source == "wrist" and hb.fallback
    x0, y0, x1, y1 = hb.box
    assert (x1 - x0, y1 - y0) == (side, side)
    assert x0 <= 320 < x1 and y0 <= 240 < y1
    # Near a corner the square shifts inward instead of shrinking.
    x0, y0, x1, y1 = hand_box(HandFrame(t=0, wrist=(630, 5)), 640, 480).box
    assert (x1, y0) == (640, 0) and (x1 - x0, y1 - y0) == (side, side)


def test_hand_box_frame_fallback_and_unusable_boxes():
    assert hand_box(None, 640, 480).box == (0, 0, 640, 480)
    assert hand_box(HandFrame(t=0, wrist=None), 640, 480).source == "frame"
    # A box entirely outside the image counts as missing: the wrist decides.
    hb = hand_box(HandFrame(t=0, wrist=(100, 100), bbox=(700, 10, 800, 50)), 640, 480)
    assert hb.source == "wrist"
    hb = hand_box(HandFrame(t=0, wrist=None, bbox=(50, 60, 10, 70)), 640, 480)
    assert hb.source == "frame"
