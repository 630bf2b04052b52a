"""The localizer's grid image: R x C frames, numbered 1..R*C in time order, row-major.

Layout: tile k (1-based) sits at row `(k - 1) // C`, column `(k - 1) % C`, and carries badge k at its
top-left corner (see `badge`). Tiles are separated by white gutters `gutter` px wide; there is no outer
border, so tile k spans `x in [c * (tile_w + gutter), c * (tile_w + gutter) + tile_w)` and likewise in y.

Size policy: every tile keeps the frame's aspect ratio and has the same size. The grid's long side is at
most `GRID_MAX_SIDE` (1536 px) and tiles are never enlarged beyond the frame's own size. Beyond 2048 px
GPT-4o's high-detail mode only shrinks the image again (see `tokens`), so a larger grid buys nothing and
a grid of 1536 x 1152 costs the same 765 tokens as one of 1024 x 768 while keeping tiles large.
The gutter is about 1 % of the frame's short side at that scale, at least 2 px.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from egoloc_jax.visual._image import check_rgb, resize_to, solid
from egoloc_jax.visual.badge import draw_badge

GRID_MAX_SIDE = 1536
GUTTER_FRAC = 0.01
GUTTER_MIN_PX = 2
GUTTER_RGB = (255, 255, 255)

__all__ = ["GRID_MAX_SIDE", "GridGeometry", "compose_grid", "grid_geometry"]


@dataclass(frozen=True)
class GridGeometry:
    rows: int
    cols: int
    tile_width: int
    tile_height: int
    gutter: int
    width: int
    height: int

    def tile_rect(self, tile: int) -> tuple[int, int, int, int]:
        """(x0, y0, x1, y1), half-open, of 1-based `tile` in the grid image."""
        if not 1 <= tile <= self.rows * self.cols:
            raise ValueError(f"tile: expected 1..{self.rows * self.cols}, got {tile!r}")
        r, c = divmod(tile - 1, self.cols)
        x0 = c * (self.tile_width + self.gutter)
        y0 = r * (self.tile_height + self.gutter)
        return x0, y0, x0 + self.tile_width, y0 + self.tile_height


def grid_geometry(
    frame_width: int, frame_height: int, rows: int, cols: int, *, max_side: int = GRID_MAX_SIDE
) -> GridGeometry:
    """Tile and gutter sizes for frames of the given size, by the module's size policy."""
    if rows < 1 or cols < 1:
        raise ValueError(f"grid: rows and cols must be >= 1, got {rows} x {cols}")
    if frame_width < 1 or frame_height < 1:
        raise ValueError(f"frame size: expected positive, got {frame_width} x {frame_height}")
    w, h = float(frame_width), float(frame_height)
    s0 = min(1.0, max_side / (cols * w), max_side / (rows * h))
    gutter = max(GUTTER_MIN_PX, round(GUTTER_FRAC * min(w, h) * s0))
    s = min(
        1.0,
        (max_side - (cols - 1) * gutter) / (cols * w),
        (max_side - (rows - 1) * gutter) / (rows * h),
    )
    tw = max(8, math.floor(w * s))
    th = max(8, math.floor(h * s))
    return GridGeometry(
        rows=rows,
        cols=cols,
        tile_width=tw,
        tile_height=th,
        gutter=gutter,
        width=cols * tw + (cols - 1) * gutter,
        height=rows * th + (rows - 1) * gutter,
    )


def compose_grid(
    frames: Sequence[np.ndarray],
    rows: int,
    cols: int,
    *,
    max_side: int = GRID_MAX_SIDE,
    numbered: bool = True,
) -> tuple[np.ndarray, GridGeometry]:
    """Tile `frames` (time order, all the same size) row-major into one numbered uint8 RGB image."""
    if len(frames) != rows * cols:
        raise ValueError(
            f"frames: a {rows} x {cols} grid needs {rows * cols} frames, got {len(frames)}"
        )
    tiles = [check_rgb(f, f"frames[{i}]") for i, f in enumerate(frames)]
    fh, fw = tiles[0].shape[:2]
    for i, t in enumerate(tiles):
        if t.shape[:2] != (fh, fw):
            raise ValueError(
                f"frames[{i}]: size {t.shape[1]} x {t.shape[0]} differs from {fw} x {fh}"
            )
    g = grid_geometry(fw, fh, rows, cols, max_side=max_side)
    canvas = solid(g.height, g.width, GUTTER_RGB)
    for k, tile in enumerate(tiles, start=1):
        x0, y0, x1, y1 = g.tile_rect(k)
        canvas[y0:y1, x0:x1] = resize_to(tile, g.tile_width, g.tile_height)
        if numbered:
            draw_badge(canvas, x0, y0, g.tile_width, g.tile_height, str(k))
    return canvas, g
