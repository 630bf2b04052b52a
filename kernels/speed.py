"""Wrist speed from a padded trajectory (the paper's V_t, Sec. 3.3).

``V_t = ||H_{t+1} - H_t|| / delta`` for ``t < L - 1`` and ``V_{L-1} = V_{L-2}`` (0-based), with
``delta = 1 / fps``. Positions may be 3D (metres, giving m/s) or 2D image points (pixels, giving
pixels/s: the paper's SASS-2D mode). Outputs at ``t >= L`` are 0; a clip with ``L == 1`` has
speed 0.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from egoloc_jax.kernels._types import Array, Float, Int

__all__ = ["batched_speed", "speed"]


def speed(
    h: Float[Array, "T D"], length: Int[Array, ""] | int, *, fps: float
) -> Float[Array, " T"]:
    """Speed of one padded trajectory ``h[T, D]`` (D = 2 or 3) with valid length ``length``."""
    h = jnp.asarray(h)
    if h.ndim != 2:
        raise ValueError(f"speed: h: expected shape [T, D], got {h.shape}")
    if not fps > 0:
        raise ValueError(f"speed: fps: must be positive, got {fps!r}")
    t_len = h.shape[0]
    length = jnp.clip(jnp.asarray(length, jnp.int32), 1, t_len)
    step = jnp.linalg.norm(h[1:] - h[:-1], axis=-1) * jnp.asarray(fps, h.dtype)
    t = jnp.arange(t_len)
    v = jnp.concatenate([step, jnp.zeros((1,), h.dtype)])
    last = v[jnp.maximum(length - 2, 0)]
    v = jnp.where(t == length - 1, last, v)
    return jnp.where((t < length) & (length > 1), v, jnp.zeros((), h.dtype))


def batched_speed(
    h: Float[Array, "B T D"], length: Int[Array, " B"], *, fps: float
) -> Float[Array, "B T"]:
    """`speed` over a batch of clips in one bucket (one fps for the batch)."""
    return jax.vmap(lambda hi, li: speed(hi, li, fps=fps))(h, length)
