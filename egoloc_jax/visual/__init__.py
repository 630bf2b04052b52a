"""Visual prompts: the images each VLM role is shown (issue 5, item 1; docs/visual_prompts.md).

Pure functions over uint8 RGB arrays [H, W, 3]; the same input gives the same bytes.
"""

from egoloc_jax.visual.badge import BadgeGeometry, badge_geometry, draw_badge
from egoloc_jax.visual.boxes import (
    EPS_PX,
    WRIST_SQUARE_FRAC,
    BoxSource,
    HandBox,
    PixelBox,
    expand_box,
    hand_box,
)
from egoloc_jax.visual.crops import CROP_HEIGHT, CROP_MAX_WIDTH, compose_pair, crop
from egoloc_jax.visual.encode import JPEG_QUALITY, EncodedImage, decode_jpeg, encode_jpeg
from egoloc_jax.visual.grid import GRID_MAX_SIDE, GridGeometry, compose_grid, grid_geometry
from egoloc_jax.visual.prompt_images import (
    SINGLE_MAX_SIDE,
    VisualPrompt,
    checker_images,
    discriminator_images,
    localizer_images,
    second_round_images,
)
from egoloc_jax.visual.save import default_name, save_prompt_images
from egoloc_jax.visual.tokens import Detail, billed_size, image_tokens
from egoloc_jax.visual.window import N_ADJ_MAX, N_ADJ_MIN, Window, window_frames

__all__ = [
    "CROP_HEIGHT",
    "CROP_MAX_WIDTH",
    "EPS_PX",
    "GRID_MAX_SIDE",
    "JPEG_QUALITY",
    "N_ADJ_MAX",
    "N_ADJ_MIN",
    "SINGLE_MAX_SIDE",
    "WRIST_SQUARE_FRAC",
    "BadgeGeometry",
    "BoxSource",
    "Detail",
    "EncodedImage",
    "GridGeometry",
    "HandBox",
    "PixelBox",
    "VisualPrompt",
    "Window",
    "badge_geometry",
    "billed_size",
    "checker_images",
    "compose_grid",
    "compose_pair",
    "crop",
    "decode_jpeg",
    "default_name",
    "discriminator_images",
    "draw_badge",
    "encode_jpeg",
    "expand_box",
    "grid_geometry",
    "hand_box",
    "image_tokens",
    "localizer_images",
    "save_prompt_images",
    "second_round_images",
    "window_frames",
]
