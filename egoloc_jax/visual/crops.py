"""The discriminator's image: the hand crop of the earlier boundary frame (left) and of the later one
(right), side by side.

Layout: two panels of equal size with a white separator `SEPARATOR_PX`-ish wide between them, so the
image splits exactly at its middle column: left panel `[0, P)`, separator `[P, P + s)`, right panel
`[P + s, 2P + s)`. Each crop is resized (aspect kept) to the common height, `CROP_HEIGHT` = 512 px,
and centred in its panel; the narrower crop is padded left and right with black. If the two panels
would be wider than `CROP_MAX_WIDTH` (1024 px: two tiles of GPT-4o's 512 px grid, 425 tokens at most
for heights up to 512), both shrink together. Small crops are enlarged (cubic): the VLM sees the hand
and the object at a useful size, and no detail is lost that the crop had.
"""

from __future__ import annotations

import math

import numpy as np

from egoloc_jax.visual._image import check_rgb, resize_to, solid
from egoloc_jax.visual.boxes import PixelBox

CROP_HEIGHT = 512
CROP_MAX_WIDTH = 1024
SEPARATOR_RGB = (255, 255, 255)
PAD_RGB = (0, 0, 0)

__all__ = ["CROP_HEIGHT", "CROP_MAX_WIDTH", "compose_pair", "crop", "separator_width"]


def crop(image: np.ndarray, box: PixelBox, field: str = "image") -> np.ndarray:
    """`image[y0:y1, x0:x1]`, after checking that the box is a non-empty rectangle inside the image."""
    img = check_rgb(image, field)
    h, w = img.shape[:2]
    x0, y0, x1, y1 = (int(v) for v in box)
    if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
        raise ValueError(f"{field}: crop box {box!r} is not inside the {w} x {h} image")
    return img[y0:y1, x0:x1]


def separator_width(height: int) -> int:
    return max(4, round(height / 64))


def compose_pair(
    left: np.ndarray,
    right: np.ndarray,
    *,
    height: int = CROP_HEIGHT,
    max_width: int = CROP_MAX_WIDTH,
) -> np.ndarray:
    """Two crops side by side at a common height in equal panels, left earlier, right later."""
    a = check_rgb(left, "left")
    b = check_rgb(right, "right")

    def widths(h: int) -> tuple[int, int]:
        return tuple(max(1, round(x.shape[1] * h / x.shape[0])) for x in (a, b))  # type: ignore[return-value]

    wa, wb = widths(height)
    panel = max(wa, wb)
    # Very wide crops: shrink both until the pair fits (rounding may need a second step).
    while 2 * panel + separator_width(height) > max_width and height > 8:
        scaled = math.floor(height * (max_width - separator_width(height)) / (2 * panel))
        height = max(8, min(scaled, height - 1))
        wa, wb = widths(height)
        panel = max(wa, wb)
    sep = separator_width(height)
    canvas = solid(height, 2 * panel + sep, PAD_RGB)
    canvas[:, panel : panel + sep] = solid(height, sep, SEPARATOR_RGB)
    for x, w, offset in ((a, wa, 0), (b, wb, panel + sep)):
        x0 = offset + (panel - w) // 2
        canvas[:, x0 : x0 + w] = resize_to(x, w, height)
    return canvas
