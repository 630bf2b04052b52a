"""Tile numbers: a filled badge whose size follows the tile, so it stays legible at any resolution.

Layout: the badge sits at the tile's top-left corner, inset by a small margin. It is a black rectangle
with a thin white outline and the number in white (OpenCV's Hershey Simplex, anti-aliased), centred.
Black and white are neutral: they cannot be mistaken for skin or for a saturated object colour.

Size: the badge height is `BADGE_FRAC` of the tile's short side, at least `BADGE_MIN_PX`; the digits
fill `TEXT_FRAC` of that height, and the stroke thickness grows with the font scale. Several digits
widen the badge, never shrink them.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

BADGE_FRAC = 0.16
BADGE_MIN_PX = 18
TEXT_FRAC = 0.62
FONT = cv2.FONT_HERSHEY_SIMPLEX

__all__ = [
    "BADGE_FRAC",
    "BADGE_MIN_PX",
    "TEXT_FRAC",
    "BadgeGeometry",
    "badge_geometry",
    "draw_badge",
]


@dataclass(frozen=True)
class BadgeGeometry:
    """Where and how large a badge is, relative to its tile's top-left corner."""

    margin: int
    width: int
    height: int
    font_scale: float
    thickness: int
    outline: int
    text_width: int
    text_height: int


def badge_geometry(tile_width: int, tile_height: int, label: str) -> BadgeGeometry:
    """The badge for `label` on a tile of the given size (pure; no drawing)."""
    short = max(1, min(int(tile_width), int(tile_height)))
    height = max(BADGE_MIN_PX, round(BADGE_FRAC * short))
    (_, ref_h), _ = cv2.getTextSize("0", FONT, 1.0, 1)
    font_scale = TEXT_FRAC * height / ref_h
    thickness = max(2, round(font_scale * 1.6))
    (text_w, text_h), _ = cv2.getTextSize(label, FONT, font_scale, thickness)
    pad = max(2, round(0.28 * height))
    return BadgeGeometry(
        margin=max(2, round(0.03 * short)),
        width=max(height, text_w + 2 * pad),
        height=height,
        font_scale=font_scale,
        thickness=thickness,
        outline=max(1, round(height / 16)),
        text_width=text_w,
        text_height=text_h,
    )


def draw_badge(
    canvas: np.ndarray, x: int, y: int, tile_width: int, tile_height: int, label: str
) -> BadgeGeometry:
    """Draw `label`'s badge in place on `canvas` for the tile whose top-left corner is (x, y)."""
    g = badge_geometry(tile_width, tile_height, label)
    x0, y0 = x + g.margin, y + g.margin
    x1, y1 = x0 + g.width - 1, y0 + g.height - 1
    cv2.rectangle(canvas, (x0, y0), (x1, y1), (0, 0, 0), thickness=-1)
    cv2.rectangle(canvas, (x0, y0), (x1, y1), (255, 255, 255), thickness=g.outline)
    # Centre the glyphs' ink box: putText anchors at the baseline's left end.
    tx = x0 + (g.width - g.text_width) // 2
    ty = y0 + (g.height + g.text_height) // 2
    cv2.putText(
        canvas, label, (tx, ty), FONT, g.font_scale, (255, 255, 255), g.thickness, cv2.LINE_AA
    )
    return g
