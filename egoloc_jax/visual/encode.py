"""JPEG encoding of what the VLM is sent, with its hash and its GPT-4o token cost.

Policy: baseline JPEG at quality `JPEG_QUALITY` (90) with 4:4:4 chroma (no colour subsampling, so the
thin boundary between a skin-coloured hand and a saturated object stays sharp, as do the badges). Huffman
tables are not optimised: that would save about a tenth of the bytes for twice the encoding time. An image whose long side exceeds `max_side`
is first shrunk to it (2 x 2 averaging, then bilinear). The same pixels always give the same bytes with the same
OpenCV build; the sha256 of the bytes is the image's identity in cache keys and sidecars.
"""

from __future__ import annotations

import base64
import hashlib
from dataclasses import dataclass

import cv2
import numpy as np

from egoloc_jax.visual._image import check_rgb, fit_long_side, resize_to
from egoloc_jax.visual.tokens import Detail, image_tokens

JPEG_QUALITY = 90
MIME = "image/jpeg"

__all__ = ["JPEG_QUALITY", "MIME", "EncodedImage", "decode_jpeg", "encode_jpeg"]


@dataclass(frozen=True)
class EncodedImage:
    """One image exactly as sent: JPEG bytes, their sha256 (hex), pixel size, detail and token cost."""

    data: bytes
    sha256: str
    width: int
    height: int
    detail: Detail
    tokens: int
    mime: str = MIME

    def data_url(self) -> str:
        """`data:image/jpeg;base64,...`, the form an OpenAI-compatible `image_url` part takes."""
        return f"data:{self.mime};base64,{base64.b64encode(self.data).decode('ascii')}"

    def summary(self) -> dict[str, object]:
        """JSON-ready description (no pixels) for sidecars and call logs."""
        return {
            "sha256": self.sha256,
            "width": self.width,
            "height": self.height,
            "bytes": len(self.data),
            "detail": self.detail,
            "tokens": self.tokens,
        }


def encode_jpeg(
    image: np.ndarray,
    *,
    max_side: int | None = None,
    quality: int = JPEG_QUALITY,
    detail: Detail = "high",
) -> EncodedImage:
    """Encode a uint8 RGB [H, W, 3] image by the module's policy."""
    img = check_rgb(image, "image")
    if not 1 <= int(quality) <= 100:
        raise ValueError(f"quality: expected 1..100, got {quality!r}")
    if max_side is not None:
        w, h = fit_long_side(img.shape[1], img.shape[0], int(max_side))
        img = resize_to(img, w, h)
    bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    params = [
        cv2.IMWRITE_JPEG_QUALITY,
        int(quality),
        cv2.IMWRITE_JPEG_SAMPLING_FACTOR,
        cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444,
    ]
    ok, buf = cv2.imencode(".jpg", bgr, params)
    if not ok:
        raise ValueError(f"image: OpenCV could not encode a {img.shape[1]} x {img.shape[0]} JPEG")
    data = buf.tobytes()
    height, width = img.shape[:2]
    return EncodedImage(
        data=data,
        sha256=hashlib.sha256(data).hexdigest(),
        width=int(width),
        height=int(height),
        detail=detail,
        tokens=image_tokens(int(width), int(height), detail),
    )


def decode_jpeg(data: bytes) -> np.ndarray:
    """Decode JPEG (or PNG) bytes to uint8 RGB [H, W, 3]; ValueError when they are not an image."""
    arr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if arr is None:
        raise ValueError("image: bytes are not a decodable image")
    return cv2.cvtColor(arr, cv2.COLOR_BGR2RGB)
