"""Input checks and resizing shared by the image builders (private)."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["check_rgb", "resize_to"]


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
    """Resize to exactly `width` x `height`: area averaging to shrink (no aliasing), cubic to enlarge."""
    h, w = image.shape[:2]
    if (w, h) == (width, height):
        return image
    shrink = width <= w and height <= h
    interp = cv2.INTER_AREA if shrink else cv2.INTER_CUBIC
    return cv2.resize(image, (int(width), int(height)), interpolation=interp)


def fit_long_side(width: int, height: int, max_side: int) -> tuple[int, int]:
    """The size with the long side at most `max_side`, aspect kept, never enlarged."""
    s = min(1.0, max_side / max(width, height))
    return max(1, int(width * s)), max(1, int(height * s))
