"""GPT-4o's image token cost, by OpenAI's published tile rule.

We record what each image would cost so that a run's token budget and its rate limiter see the images
before any endpoint bills them. The rule (OpenAI vision pricing, GPT-4o and GPT-4o-mini class models):

- detail "low": a flat 85 tokens, whatever the size;
- detail "high": scale the image to fit inside 2048 x 2048 (aspect kept), then scale it down so that its
  shortest side is 768 px, count the 512 px tiles that cover the result, and charge 170 per tile plus 85.

Neither step enlarges an image: a 512 x 512 image stays 512 x 512 and costs one tile (255 tokens), as
OpenAI's worked examples and its reference calculation do.
"""

from __future__ import annotations

import math
from typing import Literal

Detail = Literal["high", "low"]

BASE_TOKENS = 85
TILE_TOKENS = 170
TILE_PX = 512
FIT_PX = 2048
SHORT_SIDE_PX = 768

__all__ = [
    "BASE_TOKENS",
    "FIT_PX",
    "SHORT_SIDE_PX",
    "TILE_PX",
    "TILE_TOKENS",
    "Detail",
    "billed_size",
    "image_tokens",
]


def billed_size(width: int, height: int) -> tuple[int, int]:
    """The size the endpoint tiles at detail "high" (after its two downscaling steps)."""
    if width <= 0 or height <= 0:
        raise ValueError(f"image size: width and height must be positive, got {width} x {height}")
    w, h = float(width), float(height)
    if max(w, h) > FIT_PX:
        s = FIT_PX / max(w, h)
        w, h = w * s, h * s
    if min(w, h) > SHORT_SIDE_PX:
        s = SHORT_SIDE_PX / min(w, h)
        w, h = w * s, h * s
    # Round to whole pixels, as a resize would; 1e-9 absorbs float noise on exact multiples.
    return max(1, math.floor(w + 1e-9)), max(1, math.floor(h + 1e-9))


def image_tokens(width: int, height: int, detail: Detail = "high") -> int:
    """Tokens GPT-4o bills for one image of `width` x `height` at `detail`."""
    if detail == "low":
        if width <= 0 or height <= 0:
            raise ValueError(
                f"image size: width and height must be positive, got {width} x {height}"
            )
        return BASE_TOKENS
    if detail != "high":
        raise ValueError(f"detail: expected 'high' or 'low', got {detail!r}")
    w, h = billed_size(width, height)
    tiles = math.ceil(w / TILE_PX) * math.ceil(h / TILE_PX)
    return BASE_TOKENS + TILE_TOKENS * tiles
