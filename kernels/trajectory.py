"""The wrist trajectory in frame 0's coordinates: egomotion removed, jumps rejected, gaps filled.

Order of work (`global_trajectory`):

1. ``wrist_global[t] = poses[t] @ [wrist_cam[t], 1]`` (``poses[t]`` maps frame t's camera into
   frame 0's, DESIGN.md §3), so the camera's own motion cannot look like a jump;
2. jump rejection (`reject_jumps`): a valid frame farther than
   ``max_speed * radius / fps + slack`` from the coordinate-wise median of the valid frames in
   ``[t - radius, t + radius]`` (itself included) becomes invalid. The median ignores a lone
   spike (depth read on the background) and, with ``radius = 2``, two adjacent ones, where a
   test against the immediate neighbours would not;
3. gap filling (`fill_gaps`): invalid frames inside the valid length are linearly interpolated
   between the nearest valid frames, held at the ends, and flagged ``interpolated``.

The same functions serve the 2D mode on image points, with ``max_speed`` and ``slack`` in pixels.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from egoloc_jax.kernels._types import Array, Bool, Float, Int

__all__ = [
    "Trajectory",
    "batched_global_trajectory",
    "fill_gaps",
    "global_trajectory",
    "reject_jumps",
    "to_global",
]


class Trajectory(NamedTuple):
    """A filled trajectory: positions, frames measured and kept, frames interpolated, any-valid."""

    points: Float[Array, "T D"]
    valid: Bool[Array, " T"]
    interpolated: Bool[Array, " T"]
    has_data: Bool[Array, ""]


def to_global(wrist_cam: Float[Array, "T 3"], poses: Float[Array, "T 4 4"]) -> Float[Array, "T 3"]:
    """Apply each frame's pose to its camera point."""
    poses = jnp.asarray(poses, wrist_cam.dtype)
    return jnp.einsum("tij,tj->ti", poses[:, :3, :3], wrist_cam) + poses[:, :3, 3]


def reject_jumps(
    points: Float[Array, "T D"],
    valid: Bool[Array, " T"],
    length: Int[Array, ""] | int,
    *,
    fps: float,
    max_speed: float = 2.0,
    slack: float = 0.05,
    radius: int = 2,
) -> Bool[Array, " T"]:
    """Validity after dropping frames that jump away from their local median (see module doc)."""
    t_len = points.shape[0]
    t = jnp.arange(t_len)
    valid = valid & (t < length)
    offs = jnp.arange(-radius, radius + 1)
    idx = t[:, None] + offs[None, :]  # [T, 2r+1]
    inb = (idx >= 0) & (idx < t_len)
    idx_c = jnp.clip(idx, 0, t_len - 1)
    nb_ok = inb & valid[idx_c]
    nb = points[idx_c]  # [T, 2r+1, D]
    vals = jnp.where(nb_ok[..., None], nb, jnp.nan)
    med = jnp.nanmedian(vals, axis=1)  # [T, D]; all-NaN rows only where the frame is invalid
    dev = jnp.linalg.norm(points - jnp.where(jnp.isfinite(med), med, points), axis=-1)
    thresh = jnp.asarray(max_speed * radius / fps + slack, points.dtype)
    return valid & (dev <= thresh)


def fill_gaps(
    points: Float[Array, "T D"], valid: Bool[Array, " T"], length: Int[Array, ""] | int
) -> Trajectory:
    """Linear interpolation over invalid frames within ``[0, L)``; ends hold the nearest value."""
    t_len = points.shape[0]
    t = jnp.arange(t_len)
    valid = valid & (t < length)
    prev = jax.lax.cummax(jnp.where(valid, t, -1))
    nxt = jax.lax.cummin(jnp.where(valid, t, t_len), reverse=True)
    has_prev = prev >= 0
    has_next = nxt < t_len
    p = jnp.clip(prev, 0, t_len - 1)
    n = jnp.clip(nxt, 0, t_len - 1)
    p = jnp.where(has_prev, p, n)
    n = jnp.where(has_next, n, p)
    span = jnp.maximum(n - p, 1).astype(points.dtype)
    w = jnp.where(n > p, (t - p).astype(points.dtype) / span, 0)[:, None]
    filled = points[p] * (1 - w) + points[n] * w
    has_data = jnp.any(valid)
    inside = t < length
    out = jnp.where((inside & has_data)[:, None], filled, 0)
    out = jnp.where(valid[:, None], points, out)
    interpolated = inside & ~valid & has_data
    return Trajectory(points=out, valid=valid, interpolated=interpolated, has_data=has_data)


def global_trajectory(
    wrist_cam: Float[Array, "T 3"],
    valid: Bool[Array, " T"],
    length: Int[Array, ""] | int,
    poses: Float[Array, "T 4 4"],
    *,
    fps: float,
    max_speed: float = 2.0,
    slack: float = 0.05,
    radius: int = 2,
) -> Trajectory:
    """Camera wrist points to the filled, jump-free trajectory in frame 0's coordinates."""
    g = to_global(jnp.asarray(wrist_cam), poses)
    keep = reject_jumps(g, valid, length, fps=fps, max_speed=max_speed, slack=slack, radius=radius)
    return fill_gaps(g, keep, length)


def batched_global_trajectory(
    wrist_cam: Float[Array, "B T 3"],
    valid: Bool[Array, "B T"],
    length: Int[Array, " B"],
    poses: Float[Array, "B T 4 4"],
    *,
    fps: float,
    max_speed: float = 2.0,
    slack: float = 0.05,
    radius: int = 2,
) -> Trajectory:
    """`global_trajectory` over a batch of clips in one bucket."""
    return jax.vmap(
        lambda w, v, n, p: global_trajectory(
            w, v, n, p, fps=fps, max_speed=max_speed, slack=slack, radius=radius
        )
    )(wrist_cam, valid, length, poses)
