"""The hand box that the discriminator crops, and its fallback when the hand source has none.

Boxes are integer pixel rectangles `(x0, y0, x1, y1)`, half-open: the crop is `img[y0:y1, x0:x1]`. A
source box `[x0, y0, x1, y1]` in continuous pixel coordinates is widened to whole pixels (floor of the
low corner, ceil of the high one), so a crop never cuts into the detected hand.

Fallback rule, in order (the `source` field says which applied):

1. `"bbox"`: the source's box for that frame, expanded by `eps_px` on each side and clipped to the image;
2. `"wrist"`: no box but a wrist keypoint: a square of side `WRIST_SQUARE_FRAC * min(width, height)`
   centred on the wrist, shifted (not shrunk) to stay inside the image. The square is generous because
   the fingers and the touched object lie beyond the wrist, in a direction we do not know;
3. `"frame"`: neither: the whole frame.

A source box that is not finite, inverted, or entirely outside the image counts as missing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from egoloc_jax.io.types import HandFrame

PixelBox = tuple[int, int, int, int]
BoxSource = Literal["bbox", "wrist", "frame"]

EPS_PX = 10
WRIST_SQUARE_FRAC = 0.5

__all__ = [
    "EPS_PX",
    "WRIST_SQUARE_FRAC",
    "BoxSource",
    "HandBox",
    "PixelBox",
    "expand_box",
    "hand_box",
]


@dataclass(frozen=True)
class HandBox:
    """An integer crop box inside the image, and where it came from."""

    box: PixelBox
    source: BoxSource

    @property
    def fallback(self) -> bool:
        """True when the hand source had no usable box for the frame."""
        return self.source != "bbox"


def _check_size(width: int, height: int) -> None:
    if int(width) <= 0 or int(height) <= 0:
        raise ValueError(f"image size: width and height must be positive, got {width} x {height}")


def expand_box(box: Sequence[float], eps_px: float, width: int, height: int) -> PixelBox:
    """Expand `box` by `eps_px` on each side, snap outwards to whole pixels, and clip to the image.

    The result always holds at least one pixel and lies inside `[0, width) x [0, height)`. Raises
    ValueError (field `bbox`) for a box that is not four finite numbers with x0 <= x1 and y0 <= y1.
    """
    _check_size(width, height)
    if len(box) != 4:
        raise ValueError(f"bbox: expected [x0, y0, x1, y1], got {list(box)!r}")
    x0, y0, x1, y1 = (float(v) for v in box)
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
        raise ValueError(f"bbox: coordinates must be finite, got {list(box)!r}")
    if x1 < x0 or y1 < y0:
        raise ValueError(f"bbox: expected x0 <= x1 and y0 <= y1, got {list(box)!r}")
    if not math.isfinite(eps_px) or eps_px < 0:
        raise ValueError(f"eps_px: expected a finite value >= 0, got {eps_px!r}")
    ix0 = min(max(math.floor(x0 - eps_px), 0), width - 1)
    iy0 = min(max(math.floor(y0 - eps_px), 0), height - 1)
    ix1 = max(min(math.ceil(x1 + eps_px), width), ix0 + 1)
    iy1 = max(min(math.ceil(y1 + eps_px), height), iy0 + 1)
    return ix0, iy0, ix1, iy1


def _usable(box: Sequence[float] | None, width: int, height: int) -> bool:
    if box is None or len(box) != 4:
        return False
    x0, y0, x1, y1 = (float(v) for v in box)
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)) or x1 < x0 or y1 < y0:
        return False
    # Entirely outside the image: the detector saw nothing here.
    return x1 > 0 and y1 > 0 and x0 < width and y0 < height


def _wrist_square(u: float, v: float, width: int, height: int) -> PixelBox:
    side = max(1, min(round(WRIST_SQUARE_FRAC * min(width, height)), width, height))
    x0 = min(max(round(u - side / 2), 0), width - side)
    y0 = min(max(round(v - side / 2), 0), height - side)
    return x0, y0, x0 + side, y0 + side


def hand_box(hand: HandFrame | None, width: int, height: int, *, eps_px: float = EPS_PX) -> HandBox:
    """The discriminator's crop box for one frame, by the module's documented fallback rule."""
    _check_size(width, height)
    bbox = hand.bbox if hand is not None else None
    if bbox is not None and _usable(bbox, width, height):
        return HandBox(expand_box(bbox, eps_px, width, height), "bbox")
    if hand is not None and hand.wrist is not None:
        u, v = float(hand.wrist[0]), float(hand.wrist[1])
        if math.isfinite(u) and math.isfinite(v):
            u = min(max(u, 0.0), width - 1.0)
            v = min(max(v, 0.0), height - 1.0)
            return HandBox(_wrist_square(u, v, width, height), "wrist")
    return HandBox((0, 0, int(width), int(height)), "frame")
