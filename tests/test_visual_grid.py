"""The localizer's grid: time order, numbering, size policy and legible badges."""

from __future__ import annotations

import numpy as np
import pytest

from egoloc_jax.visual import (
    GRID_MAX_SIDE,
    badge_geometry,
    compose_grid,
    decode_jpeg,
    draw_badge,
    grid_geometry,
    localizer_images,
    window_frames,
)


def flat_colours(n: int) -> np.ndarray:
    """n well-separated flat colours (pairwise distance >= 40 in RGB)."""
    levels = (30, 110, 190, 250)
    cube = np.array([(r, g, b) for r in levels for g in levels for b in levels], dtype=np.uint8)
    if n > len(cube):
        raise ValueError(f"at most {len(cube)} colours")
    return cube[np.arange(n) * 7 % len(cube)]


def clip_of_flat_frames(num_frames: int, width: int = 320, height: int = 240) -> np.ndarray:
    colours = flat_colours(num_frames)
    assert len(np.unique(colours, axis=0)) == num_frames
    return np.broadcast_to(colours[:, None, None, :], (num_frames, height, width, 3)).copy()


def nearest(colours: np.ndarray, pixel: np.ndarray) -> int:
    return int(np.argmin(np.abs(colours.astype(int) - pixel.astype(int)).sum(axis=1)))


@pytest.mark.parametrize("n_adj", [2, 3, 4, 5, 6])
def test_tile_k_holds_frame_k_minus_1_in_the_sent_jpeg(n_adj):
    num_frames = 40
    rgb = clip_of_flat_frames(num_frames)
    colours = rgb[:, 0, 0]
    window = window_frames(17, n_adj, num_frames)
    prompt = localizer_images(rgb, window)
    image = decode_jpeg(prompt.images[0].data)
    g = grid_geometry(320, 240, n_adj, n_adj)
    assert image.shape == (g.height, g.width, 3)
    # Locate tiles independently of the code under test: row-major, the image split evenly.
    th, tw = image.shape[0] / n_adj, image.shape[1] / n_adj
    for k in range(1, window.n_tiles + 1):
        row, col = divmod(k - 1, n_adj)
        # Bottom-right quarter of the tile: away from the badge at the top-left corner.
        ys = slice(int((row + 0.55) * th), int((row + 0.9) * th))
        xs = slice(int((col + 0.55) * tw), int((col + 0.9) * tw))
        mean = image[ys, xs].reshape(-1, 3).mean(axis=0)
        assert nearest(colours, mean) == window.frames[k - 1]
        assert np.abs(mean - colours[window.frames[k - 1]]).max() < 6
        assert g.tile_rect(k)[:2] == (
            col * (g.tile_width + g.gutter),
            row * (g.tile_height + g.gutter),
        )
    assert prompt.tiles == {k: f for k, f in enumerate(window.frames, 1)}


def test_tiles_carry_their_own_number():
    rgb = clip_of_flat_frames(9)
    grid, g = compose_grid(list(rgb), 3, 3)
    for k in range(1, 10):
        row, col = divmod(k - 1, 3)  # row-major, computed here rather than asked of the code
        x0, y0 = col * (g.tile_width + g.gutter), row * (g.tile_height + g.gutter)
        b = badge_geometry(g.tile_width, g.tile_height, str(k))
        region = (slice(y0, y0 + b.margin + b.height), slice(x0, x0 + b.margin + b.width))
        for label in (str(k), str(k % 9 + 1)):
            ref = np.ascontiguousarray(rgb[k - 1][: g.tile_height, : g.tile_width])
            draw_badge(ref, 0, 0, g.tile_width, g.tile_height, label)
            same = np.array_equal(grid[region], ref[: b.margin + b.height, : b.margin + b.width])
            assert same == (label == str(k))
        # The badge is black and white: high contrast whatever the frame's colour.
        badge = grid[
            y0 + b.margin + b.outline + 1 : y0 + b.margin + b.height - b.outline - 1,
            x0 + b.margin + b.outline + 1 : x0 + b.margin + b.width - b.outline - 1,
        ]
        assert (badge.max(axis=2) < 40).mean() > 0.4 and (badge.min(axis=2) > 215).mean() > 0.05


def test_badge_grows_with_the_tile():
    sizes = [(64, 48), (128, 96), (256, 192), (512, 384), (1024, 768)]
    geoms = [badge_geometry(w, h, "16") for w, h in sizes]
    heights = [g.height for g in geoms]
    assert heights == sorted(heights) and heights[-1] >= 4 * heights[1]
    assert [g.font_scale for g in geoms] == sorted(g.font_scale for g in geoms)
    assert [g.thickness for g in geoms] == sorted(g.thickness for g in geoms)
    assert all(g.text_width < g.width and g.text_height < g.height for g in geoms)
    # Legible floor: even a tiny tile gets an 18 px badge, and the digits fill most of it.
    assert geoms[0].height >= 18 and geoms[0].text_height >= 0.5 * geoms[0].height
    # Ink grows with the tile too: count white pixels drawn on black tiles.
    ink = []
    for w, h in sizes:
        tile = np.zeros((h, w, 3), np.uint8)
        draw_badge(tile, 0, 0, w, h, "16")
        ink.append(int((tile.min(axis=2) > 200).sum()))
    assert ink == sorted(ink) and ink[-1] > 10 * ink[0]


def test_grid_size_policy():
    # Native size when it fits; long side capped otherwise; frame aspect kept.
    g = grid_geometry(640, 480, 2, 2)
    assert (g.tile_width, g.tile_height) == (640, 480)
    for n in (3, 4, 5, 6):
        g = grid_geometry(640, 480, n, n)
        assert max(g.width, g.height) <= GRID_MAX_SIDE
        assert max(g.width, g.height) >= GRID_MAX_SIDE - n  # tiles stay as large as allowed
        assert abs(g.tile_width / g.tile_height - 4 / 3) < 0.02
    g = grid_geometry(1920, 1080, 2, 2)
    assert max(g.width, g.height) <= GRID_MAX_SIDE and g.gutter >= 2


def test_grid_input_errors():
    rgb = clip_of_flat_frames(4)
    with pytest.raises(ValueError, match="frames"):
        compose_grid(list(rgb[:3]), 2, 2)
    with pytest.raises(ValueError, match=r"frames\[2\]"):
        compose_grid([rgb[0], rgb[1], rgb[2][:100], rgb[3]], 2, 2)
    with pytest.raises(ValueError, match=r"frames\[0\]"):
        compose_grid([rgb[0].astype(np.float32), rgb[1], rgb[2], rgb[3]], 2, 2)
