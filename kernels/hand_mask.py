"""Which depth pixels belong to the moving hand, so that registration ignores them.

The hand and forearm move on their own; if their pixels entered the point-to-plane registration,
hand motion would be read as camera motion and cancelled out of the very trajectory we measure.
The hand source gives a box around palm and fingers; the forearm continues past it toward the
bottom of the image in an egocentric view. The mask is:

- the hand box, expanded by `margin` times its size on every side; and
- the forearm corridor: below the box's top edge, in columns widened by `margin` on each side of
  the box, the pixels no farther than `depth_band_m` behind the hand's depth. The hand's depth is
  the robust wrist depth of the back-projection stage (`backproject.wrist_point`), so the mask
  costs no sort of its own. Pixels far behind the hand there (desk, floor) stay usable.

Frames without a box exclude nothing, and frames without a hand depth exclude the box alone: the
robust weights of the registration handle what is left.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from egoloc_jax.kernels._types import Array, Bool, Float

__all__ = ["batched_hand_exclusion", "hand_exclusion_mask"]


def hand_exclusion_mask(
    depth: Float[Array, "H W"],
    box: Float[Array, " 4"],
    box_valid: Bool[Array, ""],
    hand_depth: Float[Array, ""],
    *,
    margin: float = 0.25,
    depth_band_m: float = 0.15,
) -> Bool[Array, "H W"]:
    """True where a pixel of one frame must be left out of the registration.

    hand_depth: metres, 0 when unknown (then only the expanded box is excluded).
    """
    height, width = depth.shape
    rows = jnp.arange(height, dtype=depth.dtype)[:, None]
    cols = jnp.arange(width, dtype=depth.dtype)[None, :]
    x0, y0, x1, y1 = box[0], box[1], box[2], box[3]
    pad_x = margin * (x1 - x0)
    pad_y = margin * (y1 - y0)
    in_cols = (cols >= x0 - pad_x) & (cols <= x1 + pad_x)
    in_box = in_cols & (rows >= y0 - pad_y) & (rows <= y1 + pad_y)
    hand_depth = jnp.asarray(hand_depth, depth.dtype)
    corridor = in_cols & (rows >= y0) & (depth > 0) & (depth <= hand_depth + depth_band_m)
    return box_valid & (in_box | (corridor & (hand_depth > 0)))


def batched_hand_exclusion(
    depth: Float[Array, "T H W"],
    boxes: Float[Array, "T 4"],
    box_valid: Bool[Array, " T"],
    hand_depth: Float[Array, " T"],
    *,
    margin: float = 0.25,
    depth_band_m: float = 0.15,
) -> Bool[Array, "T H W"]:
    """hand_exclusion_mask over the frames of a clip."""

    def one(d: Array, b: Array, v: Array, z: Array) -> Array:
        return hand_exclusion_mask(d, b, v, z, margin=margin, depth_band_m=depth_band_m)

    return jax.vmap(one)(depth, boxes, box_valid, hand_depth)
