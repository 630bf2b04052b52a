"""Input checks and resizing shared by the image builders (private)."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["check_rgb", "fit_long_side", "resize_to", "solid"]


def check_rgb(image: np.ndarray, field: str) -> np.ndarray:
    """A C-contiguous uint8 [H, W, 3] view of `image`; ValueError naming `field` otherwise."""
    arr = np.asarray(image)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 3:
        raise ValueError(
            f"{field}: expected a uint8 RGB array [H, W, 3], got {arr.dtype} {tuple(arr.shape)}"
        )
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"{field}: image is empty, shape {tuple(arr.shape)}")
    return np.ascontiguousarray(arr)


def resize_to(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """Resize to exactly `width` x `height` without aliasing; cubic to enlarge.

    Shrinking halves the image while the remaining factor is below 1/2 (bilinear at exactly 1/2
    averages each 2 x 2 block), then finishes with bilinear interpolation, which does not alias for
    factors in [1/2, 1]. The result is within a grey level or so of OpenCV's INTER_AREA on average,
    at a sixth of its cost for non-integer factors; a corpus run resizes tens of thousands of frames.
    """
    h, w = image.shape[:2]
    width, height = int(width), int(height)
    if (w, h) == (width, height):
        return image
    if width > w or height > h:
        return cv2.resize(image, (width, height), interpolation=cv2.INTER_CUBIC)
    out = image
    while out.shape[1] >= 2 * width and out.shape[0] >= 2 * height:
        half = (out.shape[1] // 2, out.shape[0] // 2)
        out = cv2.resize(out, half, interpolation=cv2.INTER_LINEAR)
    if out.shape[:2] == (height, width):
        return out
    return cv2.resize(out, (width, height), interpolation=cv2.INTER_LINEAR)


def fit_long_side(width: int, height: int, max_side: int) -> tuple[int, int]:
    """The size with the long side at most `max_side`, aspect kept, never enlarged."""
    s = min(1.0, max_side / max(width, height))
    return max(1, int(width * s)), max(1, int(height * s))


def solid(height: int, width: int, rgb: tuple[int, int, int]) -> np.ndarray:
    """A uint8 [height, width, 3] image of one colour.

    Built from one row: NumPy broadcasting a 3-vector over a whole image runs an inner loop of
    length 3 per pixel, about 100 ms for a 1536 x 1152 canvas, against well under 1 ms this way.
    """
    row = np.tile(np.asarray(rgb, dtype=np.uint8), int(width)).reshape(1, int(width), 3)
    return np.ascontiguousarray(np.broadcast_to(row, (int(height), int(width), 3)))
