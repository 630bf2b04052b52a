"""A small 2D painter of a hand closing on a box, and contract-shaped request bodies.

Tests and benchmarks of the simulated VLM use it to make pictures whose truth is known by
construction (the gap between fingers and box) without the 3D synthetic world. It paints with the
synthetic world's palette, so it exercises the same colour classes.
"""

from __future__ import annotations

import base64
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from egoloc_jax.orchestrator.schemas import CHECKER_SCHEMA, DISCRIMINATOR_SCHEMA, LOCALIZER_SCHEMA
from egoloc_jax.synth import palette

__all__ = [
    "chat_body",
    "compose_grid",
    "compose_pair",
    "draw_hand_scene",
    "encode_data_url",
]


def _bgr(rgb: tuple[int, int, int], shade: float = 1.0) -> tuple[int, int, int]:
    return tuple(int(np.clip(c * shade, 0, 255)) for c in rgb[::-1])  # type: ignore[return-value]


def draw_hand_scene(
    gap_px: float,
    *,
    width: int = 320,
    height: int = 240,
    object_index: int = 0,
    shade: float = 1.0,
    noise: float = 4.0,
    seed: int = 0,
    in_front: bool = False,
) -> np.ndarray:
    """An RGB picture of a hand whose thumb and index finger close on a box.

    `gap_px` (at 320 x 240; scaled with the picture) is the distance between the fingers and the box:
    0 is contact. `in_front=True` paints the hand reaching across in front of the box instead, which
    touches nothing in 3D but overlaps the box in 2D.
    """
    s = min(width / 320.0, height / 240.0)
    img = np.empty((height, width, 3), np.uint8)
    img[:] = _bgr(palette.DESK)
    img[: height // 3] = _bgr(palette.WALL)
    x0, y0, x1, y1 = (round(v * s) for v in (170, 100, 215, 150))
    cv2.rectangle(img, (x0, y0), (x1, y1), _bgr(palette.OBJECT_COLOURS[object_index]), -1)
    skin = _bgr(palette.SKIN, shade)
    g = round(gap_px * s)
    t = max(2, round(8 * s))  # finger thickness
    if in_front:
        # The forearm crosses the box's middle and the palm lies beyond it.
        cy = (y0 + y1) // 2
        palm_x = x1 + round(30 * s)
        cv2.ellipse(img, (palm_x, cy), (round(28 * s), round(22 * s)), 0, 0, 360, skin, -1)
        cv2.rectangle(img, (0, cy - round(12 * s)), (palm_x, cy + round(12 * s)), skin, -1)
    else:
        palm_x = x0 - round(30 * s) - g
        cy = (y0 + y1) // 2
        cv2.ellipse(img, (palm_x, cy), (round(28 * s), round(22 * s)), 0, 0, 360, skin, -1)
        cv2.rectangle(img, (0, cy - round(12 * s)), (palm_x, cy + round(12 * s)), skin, -1)
        fx0 = palm_x + round(10 * s)
        cv2.rectangle(img, (fx0, y0 - t - g), ((x0 + x1) // 2 + round(8 * s), y0 - 1 - g), skin, -1)
        cv2.rectangle(
            img, (fx0, y1 + 1 + g), ((x0 + x1) // 2 + round(12 * s), y1 + t + g), skin, -1
        )
        # The palm side of the hand: spans the gap between the fingers.
        cv2.rectangle(img, (fx0, y0 - g), (x0 - 1 - g, y1 + g), skin, -1)
    if noise > 0:
        rng = np.random.default_rng(seed)
        jitter = rng.normal(0.0, noise, img.shape)
        img = np.clip(img.astype(np.float32) + jitter, 0, 255).astype(np.uint8)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def encode_data_url(rgb: np.ndarray, *, fmt: str = "jpeg", quality: int = 90) -> str:
    """A `data:image/...;base64,` URL of an RGB uint8 picture."""
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_JPEG_QUALITY, quality] if fmt == "jpeg" else []
    ok, buf = cv2.imencode(".jpg" if fmt == "jpeg" else ".png", bgr, params)
    if not ok:
        raise ValueError(f"fmt: OpenCV could not encode a {fmt} picture")
    return f"data:image/{fmt};base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def compose_pair(left: np.ndarray, right: np.ndarray, separator: int = 6) -> np.ndarray:
    """Two equal-height pictures with a white bar between them, as the discriminator gets them."""
    bar = np.full((left.shape[0], separator, 3), 255, np.uint8)
    return np.concatenate([left, bar, right], axis=1)


def compose_grid(tiles: Sequence[np.ndarray], rows: int, cols: int, gutter: int = 4) -> np.ndarray:
    """Equal tiles row-major with white gutters and a black number badge at each top-left."""
    th, tw = tiles[0].shape[:2]
    grid = np.full(
        (rows * th + (rows - 1) * gutter, cols * tw + (cols - 1) * gutter, 3), 255, np.uint8
    )
    for k, tile in enumerate(tiles):
        r, c = divmod(k, cols)
        y, x = r * (th + gutter), c * (tw + gutter)
        grid[y : y + th, x : x + tw] = tile
        bh = max(14, th // 6)
        cv2.rectangle(grid, (x + 2, y + 2), (x + 2 + bh, y + 2 + bh), (0, 0, 0), -1)
        cv2.putText(
            grid,
            str(k + 1),
            (x + 4, y + bh - 2),
            cv2.FONT_HERSHEY_SIMPLEX,
            bh / 30,
            (255, 255, 255),
            1,
        )
    return grid


# The schemas the pipeline sends, so the painted requests have the same shape as real ones.
_SCHEMAS: dict[str, dict[str, Any]] = {
    s.name: dict(s.json_schema) for s in (DISCRIMINATOR_SCHEMA, LOCALIZER_SCHEMA, CHECKER_SCHEMA)
}


def chat_body(
    role: str,
    image_urls: Sequence[str],
    *,
    target: str = "contact",
    grid: tuple[int, int] | None = None,
    rejected_tile: int | None = None,
    note: str = "",
    model: str = "gpt-4o",
    detail: str = "high",
) -> dict[str, Any]:
    """A chat-completions body laid out as docs/vlm_contract.md says (`note` adds a text line)."""
    if role == "discriminator":
        lines = [
            "Target transition: contact or separation",
            "Layout: two crops side by side, left earlier, right later",
        ]
    elif role == "localizer":
        rows, cols = grid or (2, 2)
        lines = [
            f"Target transition: {target}",
            f"Layout: {rows} x {cols} grid, tiles numbered 1 to {rows * cols} in time order, row-major",
        ]
        if rejected_tile is not None:
            lines.append(f"Rejected tile: {rejected_tile}")
    elif role == "checker":
        lines = [f"Target transition: {target}", "Layout: one frame"]
    else:
        raise ValueError(f"role: unknown role {role!r}")
    if note:
        lines.append(note)
    parts: list[dict[str, Any]] = [{"type": "text", "text": "\n".join(lines)}]
    parts += [{"type": "image_url", "image_url": {"url": u, "detail": detail}} for u in image_urls]
    return {
        "model": model,
        "temperature": 0.0,
        "messages": [
            {"role": "system", "content": f"You are the {role} of a hand-object contact study."},
            {"role": "user", "content": parts},
        ],
        "response_format": {
            "type": "json_schema",
            "json_schema": {"name": role, "strict": True, "schema": _SCHEMAS[role]},
        },
    }
