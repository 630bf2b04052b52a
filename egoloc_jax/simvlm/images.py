"""Pictures as a VLM receives them: base64 data URLs, cut into the parts a prompt's layout names.

Decoding uses OpenCV only. A grid is cut into equal R x C tiles; a small margin of every tile is
dropped, because grid borders and separators live there (tile numbers are thin strokes that the
perception's opening removes). Two side-by-side crops are split at a uniform separator band if the
picture has one near its middle, else at the middle.
"""

from __future__ import annotations

import base64
import binascii

import cv2
import numpy as np

__all__ = ["ImageDecodeError", "decode_data_url", "split_grid", "split_pair"]


class ImageDecodeError(ValueError):
    """An image part of a request could not be read. It names the part (the request field)."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


def decode_data_url(url: str, *, field: str = "image_url.url") -> np.ndarray:
    """Decode a `data:image/...;base64,` URL into an 8-bit BGR image."""
    if not url.startswith("data:"):
        raise ImageDecodeError(field, "only base64 data URLs are accepted (no remote fetches)")
    header, sep, payload = url.partition(",")
    if not sep or ";base64" not in header:
        raise ImageDecodeError(field, "expected 'data:image/<type>;base64,<payload>'")
    mime = header[5:].split(";", 1)[0]
    if mime not in ("image/jpeg", "image/jpg", "image/png", "image/webp"):
        raise ImageDecodeError(field, f"unsupported image type {mime!r}")
    try:
        raw = base64.b64decode(payload, validate=False)
    except (binascii.Error, ValueError) as exc:
        raise ImageDecodeError(field, f"invalid base64 ({exc})") from exc
    image = cv2.imdecode(np.frombuffer(raw, dtype=np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise ImageDecodeError(field, f"{mime} payload of {len(raw)} bytes does not decode")
    return image


def split_grid(
    image: np.ndarray, rows: int, cols: int, *, margin: float = 0.03
) -> list[np.ndarray]:
    """The R x C tiles of a grid picture, row-major, each without a thin margin."""
    h, w = image.shape[:2]
    tiles = []
    for r in range(rows):
        for c in range(cols):
            y0, y1 = round(r * h / rows), round((r + 1) * h / rows)
            x0, x1 = round(c * w / cols), round((c + 1) * w / cols)
            my = max(1, round((y1 - y0) * margin))
            mx = max(1, round((x1 - x0) * margin))
            tiles.append(image[y0 + my : y1 - my, x0 + mx : x1 - mx])
    return tiles


def split_pair(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The left and right crops of a side-by-side picture.

    Crops of different widths are usually joined with a padding band: a run of columns of one flat
    black or white. Such a band between 25% and 75% of the width is the split; else the middle is.
    """
    w = image.shape[1]
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32)
    lo, hi = w // 4, (3 * w) // 4
    band = grey[:, lo:hi]
    level = band.mean(axis=0)
    # A separator is flat and near black or near white; a flat run of desk inside a crop is not.
    flat = (band.std(axis=0) < 3.0) & ((level < 24.0) | (level > 232.0))
    best_start, best_len, start = -1, 0, -1
    for i, is_flat in enumerate(np.append(flat, False)):
        if is_flat and start < 0:
            start = i
        elif not is_flat and start >= 0:
            if i - start > best_len:
                best_start, best_len = start, i - start
            start = -1
    if best_len >= 2:
        a, b = lo + best_start, lo + best_start + best_len
        return image[:, :a], image[:, b:]
    mid = w // 2
    return image[:, :mid], image[:, mid:]
