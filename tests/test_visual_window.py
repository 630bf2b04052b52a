"""The N_adj^2 window around an anchor: centred, in range, and where the paper puts the anchor."""

from __future__ import annotations

import pytest

from egoloc_jax.visual import window_frames


@pytest.mark.parametrize("n_adj", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("num_frames", [36, 37, 50, 200])
def test_window_is_consecutive_in_range_and_holds_the_anchor(n_adj, num_frames):
    n = n_adj * n_adj
    for anchor in range(num_frames):
        w = window_frames(anchor, n_adj, num_frames)
        assert len(w.frames) == n == w.n_tiles
        assert w.frames == tuple(range(w.frames[0], w.frames[0] + n))
        assert 0 <= w.frames[0] and w.frames[-1] < num_frames
        assert w.frames[w.anchor_tile - 1] == anchor == w.tile_frame(w.anchor_tile)
        before, after = (n - 1) // 2, n // 2
        if before <= anchor < num_frames - after:
            # Away from the ends: centred, the later side taking the extra frame of an even count.
            assert w.anchor_tile == before + 1
            assert w.frames[0] == anchor - before and w.frames[-1] == anchor + after


def test_anchor_tile_matches_the_paper():
    # Paper Fig. 3: N_adj = 4, the anchor holds number 8. N_adj = 3: the centre tile.
    assert window_frames(100, 4, 300).anchor_tile == 8
    assert window_frames(100, 3, 300).anchor_tile == 5
    assert window_frames(100, 2, 300).frames == (99, 100, 101, 102)


def test_window_shifts_at_the_clip_ends():
    assert window_frames(0, 2, 10).frames == (0, 1, 2, 3)
    assert window_frames(0, 2, 10).anchor_tile == 1
    assert window_frames(9, 2, 10).frames == (6, 7, 8, 9)
    assert window_frames(9, 2, 10).anchor_tile == 4


def test_short_clip_shows_every_frame_then_repeats_the_last():
    w = window_frames(1, 2, 3)
    assert w.frames == (0, 1, 2, 2)
    assert w.anchor_tile == 2
    w = window_frames(0, 3, 1)
    assert w.frames == (0,) * 9 and w.anchor_tile == 1
    assert list(w.frames) == sorted(w.frames)


def test_tile_map_and_errors():
    w = window_frames(10, 2, 30)
    assert w.tile_map() == {1: 9, 2: 10, 3: 11, 4: 12}
    assert (w.first, w.last, w.rows, w.cols) == (9, 12, 2, 2)
    with pytest.raises(ValueError, match="frame"):
        w.tile_frame(0)
    with pytest.raises(ValueError, match="frame"):
        w.tile_frame(5)
    with pytest.raises(ValueError, match="n_adj"):
        window_frames(0, 1, 10)
    with pytest.raises(ValueError, match="n_adj"):
        window_frames(0, 7, 100)
    with pytest.raises(ValueError, match="anchor"):
        window_frames(10, 2, 10)
    with pytest.raises(ValueError, match="num_frames"):
        window_frames(0, 2, 0)


@pytest.mark.parametrize("n_adj", [2, 3, 4])
@pytest.mark.parametrize("num_frames", [16, 40, 97])
@pytest.mark.parametrize("stride", [1, 2, 6])
def test_strided_window_is_on_the_anchors_lattice_and_in_range(n_adj, num_frames, stride):
    n = n_adj * n_adj
    for anchor in range(num_frames):
        w = window_frames(anchor, n_adj, num_frames, stride=stride)
        steps = {b - a for a, b in zip(w.frames, w.frames[1:], strict=False)}
        assert len(w.frames) == n and len(steps) == 1
        step = steps.pop()
        assert 1 <= step <= stride
        assert 0 <= w.frames[0] and w.frames[-1] < num_frames
        assert w.frames[w.anchor_tile - 1] == anchor
        before, after = (n - 1) // 2, n // 2
        if stride * before <= anchor < num_frames - stride * after:
            assert step == stride and w.anchor_tile == before + 1
        elif stride * (n - 1) < num_frames:
            assert step == stride  # shifted by whole strides, never narrowed, where it fits


def test_stride_one_is_the_consecutive_window():
    for anchor in range(30):
        assert window_frames(anchor, 2, 30, stride=1) == window_frames(anchor, 2, 30)


def test_strided_window_examples_and_errors():
    assert window_frames(100, 2, 300, stride=6).frames == (94, 100, 106, 112)
    assert window_frames(2, 2, 300, stride=6).frames == (2, 8, 14, 20)  # anchor tile 1
    assert window_frames(299, 2, 300, stride=6).frames == (281, 287, 293, 299)
    # A clip too short for the span narrows the stride rather than leaving the clip.
    w = window_frames(5, 2, 10, stride=6)
    assert w.frames[w.anchor_tile - 1] == 5 and w.frames[-1] < 10
    with pytest.raises(ValueError, match="stride"):
        window_frames(5, 2, 10, stride=0)


def test_transition_frame_is_the_tile_frame_when_consecutive():
    w = window_frames(10, 3, 30)
    assert [w.transition_frame(k) for k in range(1, 10)] == list(w.frames)
    short = window_frames(1, 2, 3)  # (0, 1, 2, 2): a repeated last tile
    assert short.transition_frame(4) == 2


def test_transition_frame_of_a_strided_tile_is_the_middle_of_its_span():
    w = window_frames(100, 2, 300, stride=6)  # 94, 100, 106, 112
    # The first tile showing the new state: the change happened after the previous tile.
    assert [w.transition_frame(k) for k in range(1, 5)] == [94, 97, 103, 109]
    w3 = window_frames(100, 2, 300, stride=3)  # 97, 100, 103, 106: 98..100 -> 99
    assert w3.transition_frame(2) == 99
    with pytest.raises(ValueError, match="frame"):
        w.transition_frame(5)
