"""Token estimates made before sending, so the limiter and the budget can debit in advance.

Images follow GPT-4o's published tile rule: detail "low" costs 85 tokens; otherwise the image is
fitted within 2048 x 2048, then scaled so its shortest side is 768 px (both only ever shrink),
and costs 170 tokens per 512-px tile plus 85. The size is read from the JPEG or PNG header, so
no decoding happens. Text is estimated at about four characters per token.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass

from .errors import ImageFormatError

__all__ = [
    "TokenEstimate",
    "image_size",
    "image_tokens",
    "sniff_mime",
    "text_tokens",
]

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# SOFn markers carry the frame size; C4 (DHT), C8 (JPG) and CC (DAC) share the range but do not.
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


@dataclass(frozen=True)
class TokenEstimate:
    """Tokens a request is expected to use: prompt (text + images) and completion (max_tokens)."""

    prompt: int
    completion: int

    @property
    def total(self) -> int:
        return self.prompt + self.completion


def sniff_mime(data: bytes) -> str:
    """The MIME type of an encoded image, from its magic bytes."""
    if data.startswith(_PNG_MAGIC):
        return "image/png"
    if data.startswith(b"\xff\xd8"):
        return "image/jpeg"
    raise ImageFormatError("image.data", "neither a JPEG nor a PNG (unknown magic bytes)")


def image_size(data: bytes, field: str = "image.data") -> tuple[int, int]:
    """(width, height) read from a PNG IHDR or a JPEG SOF header, without decoding pixels."""
    if data.startswith(_PNG_MAGIC):
        if len(data) < 24 or data[12:16] != b"IHDR":
            raise ImageFormatError(field, "PNG without an IHDR chunk")
        width, height = struct.unpack(">II", data[16:24])
        return int(width), int(height)
    if data.startswith(b"\xff\xd8"):
        i = 2
        n = len(data)
        while i + 4 <= n:
            if data[i] != 0xFF:
                i += 1  # tolerate fill bytes between segments
                continue
            marker = data[i + 1]
            if marker == 0xFF:
                i += 1
                continue
            if marker in (0x01, 0xD8) or 0xD0 <= marker <= 0xD7:
                i += 2  # standalone markers carry no length
                continue
            (seg_len,) = struct.unpack(">H", data[i + 2 : i + 4])
            if marker in _JPEG_SOF:
                if i + 9 > n:
                    break
                height, width = struct.unpack(">HH", data[i + 5 : i + 9])
                return int(width), int(height)
            if marker == 0xDA:
                break  # start of scan before any frame header
            i += 2 + seg_len
        raise ImageFormatError(field, "JPEG without a readable SOF (frame size) header")
    raise ImageFormatError(field, "neither a JPEG nor a PNG (unknown magic bytes)")


def image_tokens(width: int, height: int, detail: str = "high") -> int:
    """GPT-4o's image token cost for an image of this size at this detail level."""
    if detail == "low":
        return 85
    if width <= 0 or height <= 0:
        return 85
    w, h = float(width), float(height)
    fit = min(1.0, 2048.0 / max(w, h))
    w, h = w * fit, h * fit
    short = min(w, h)
    if short > 768.0:
        w, h = w * 768.0 / short, h * 768.0 / short
    tiles = math.ceil(round(w, 6) / 512.0) * math.ceil(round(h, 6) / 512.0)
    return 170 * tiles + 85


def text_tokens(texts: Iterable[str]) -> int:
    """About four characters per token, plus a few tokens of chat framing per message part."""
    return sum(math.ceil(len(t) / 4) + 4 for t in texts) + 3
