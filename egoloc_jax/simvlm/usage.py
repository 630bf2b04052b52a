"""Token usage the way GPT-4o bills it, estimated without a tokenizer.

- Text: ceil(characters / 4) per text part (OpenAI's rule of thumb for English), plus 3 tokens of
  framing per message and 3 for the reply's priming, as in OpenAI's token-counting recipe.
- Images, GPT-4o's tile rule: `detail: low` costs 85. Otherwise (high or auto) the image is scaled
  down to fit a 2048 x 2048 square, then down so that its shortest side is at most 768; it costs
  170 per 512 x 512 tile plus 85. Images are never scaled up.
- Completion: ceil(characters / 4) of the answer text.
"""

from __future__ import annotations

import math

__all__ = ["completion_tokens", "image_tokens", "prompt_tokens", "text_tokens"]

TOKENS_PER_MESSAGE = 3
REPLY_PRIMING = 3


def text_tokens(text: str) -> int:
    return math.ceil(len(text) / 4)


def image_tokens(width: int, height: int, detail: str = "high") -> int:
    """GPT-4o's image cost for a width x height image."""
    if detail == "low":
        return 85
    w, h = float(width), float(height)
    if max(w, h) > 2048:
        s = 2048 / max(w, h)
        w, h = w * s, h * s
    if min(w, h) > 768:
        s = 768 / min(w, h)
        w, h = w * s, h * s
    # Whole pixels after the resize (1e-9 absorbs float noise on exact multiples).
    w, h = max(1, math.floor(w + 1e-9)), max(1, math.floor(h + 1e-9))
    tiles = math.ceil(w / 512) * math.ceil(h / 512)
    return 170 * tiles + 85


def prompt_tokens(
    texts: list[str] | tuple[str, ...],
    images: list[tuple[int, int, str]] | tuple[tuple[int, int, str], ...],
    message_count: int,
) -> int:
    """Prompt tokens of a request: its text parts, its (width, height, detail) images, its framing."""
    return (
        sum(text_tokens(t) for t in texts)
        + sum(image_tokens(w, h, d) for w, h, d in images)
        + TOKENS_PER_MESSAGE * message_count
        + REPLY_PRIMING
    )


def completion_tokens(answer_text: str) -> int:
    return max(1, text_tokens(answer_text))
