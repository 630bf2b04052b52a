"""Which depth pixels belong to the moving hand, so that registration ignores them.

The hand and forearm move on their own; if their pixels entered the point-to-plane registration,
hand motion would be read as camera motion and cancelled out of the very trajectory we measure.
The hand source gives a box around palm and fingers; the forearm continues past it toward the
bottom of the image in an egocentric view. The mask is:

- the hand box, expanded by `margin` times its size on every side; and
- the forearm corridor: below the box's top edge, in columns widened by `margin` on each side of
  the box, the pixels no farther than `depth_band_m` behind the hand's depth (the median valid depth
  inside the box). Pixels far behind the hand there (desk, floor) stay usable.

Frames without a box exclude nothing: the robust weights of the registration handle what is left.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from egoloc_jax.kernels._types import Array, Bool, Float

__all__ = ["batched_hand_exclusion", "hand_exclusion_mask"]


def _masked_median(values: Float[Array, " N"], valid: Bool[Array, " N"]) -> Float[Array, ""]:
    big = jnp.asarray(jnp.finfo(values.dtype).max, values.dtype)
    ordered = jnp.sort(jnp.where(valid, values, big))
    count = jnp.sum(valid)
    middle = jnp.clip((count - 1) // 2, 0, values.shape[0] - 1)
    return jnp.where(count > 0, ordered[middle], jnp.asarray(0, values.dtype))


def hand_exclusion_mask(
    depth: Float[Array, "H W"],
    box: Float[Array, " 4"],
    box_valid: Bool[Array, ""],
    *,
    margin: float = 0.25,
    depth_band_m: float = 0.15,
) -> Bool[Array, "H W"]:
    """True where a pixel of one frame must be left out of the registration."""
    height, width = depth.shape
    rows = jnp.arange(height, dtype=depth.dtype)[:, None]
    cols = jnp.arange(width, dtype=depth.dtype)[None, :]
    x0, y0, x1, y1 = box[0], box[1], box[2], box[3]
    pad_x = margin * (x1 - x0)
    pad_y = margin * (y1 - y0)
    in_cols = (cols >= x0 - pad_x) & (cols <= x1 + pad_x)
    in_box = in_cols & (rows >= y0 - pad_y) & (rows <= y1 + pad_y)
    valid_depth = depth > 0
    hand_depth = _masked_median(depth.reshape(-1), (in_box & valid_depth).reshape(-1))
    corridor = in_cols & (rows >= y0) & valid_depth & (depth <= hand_depth + depth_band_m)
    corridor = corridor & (hand_depth > 0)
    return box_valid & (in_box | corridor)


def batched_hand_exclusion(
    depth: Float[Array, "T H W"],
    boxes: Float[Array, "T 4"],
    box_valid: Bool[Array, " T"],
    *,
    margin: float = 0.25,
    depth_band_m: float = 0.15,
) -> Bool[Array, "T H W"]:
    """hand_exclusion_mask over the frames of a clip."""
    one = lambda d, b, v: hand_exclusion_mask(d, b, v, margin=margin, depth_band_m=depth_band_m)  # noqa: E731
    return jax.vmap(one)(depth, boxes, box_valid)
