"""Vertex and normal maps of a depth image on a subsampled pixel grid.

Grid cell (i, j) is pixel (u, v) = (off + stride * j, off + stride * i) with off = stride // 2, so the
grid is centred in the image. Everything is in structure-of-arrays form: a [3, h, w] array holds the
x, y and z planes, which XLA's CPU backend vectorises far better than [h, w, 3] rows.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

__all__ = ["backproject_grid", "grid_normals", "grid_offset", "grid_shape"]


def grid_offset(stride: int) -> int:
    """Pixel coordinate of the first grid cell along each axis."""
    return stride // 2


def grid_shape(height: int, width: int, stride: int) -> tuple[int, int]:
    """(h, w) of the grid that `backproject_grid` returns for an image of this size."""
    off = grid_offset(stride)
    return (height - off + stride - 1) // stride, (width - off + stride - 1) // stride


def backproject_grid(
    depth: Float[Array, "H W"], intrinsics: Float[Array, " 4"], *, stride: int
) -> tuple[Float[Array, "3 h w"], Bool[Array, "h w"]]:
    """Camera-frame points of the grid pixels, and where the depth is a reading (> 0, finite).

    intrinsics is (fx, fy, cx, cy) in pixels.
    """
    off = grid_offset(stride)
    z = depth[off::stride, off::stride]
    valid = jnp.isfinite(z) & (z > 0)
    z = jnp.where(valid, z, jnp.zeros_like(z))
    h, w = z.shape
    fx, fy, cx, cy = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]
    u = (off + stride * jnp.arange(w, dtype=z.dtype) - cx) / fx
    v = (off + stride * jnp.arange(h, dtype=z.dtype) - cy) / fy
    x = u[None, :] * z
    y = v[:, None] * z
    return jnp.stack([x, y, z]), valid


def grid_normals(
    points: Float[Array, "3 h w"], valid: Bool[Array, "h w"], *, max_jump_rel: float = 0.1
) -> tuple[Float[Array, "3 h w"], Bool[Array, "h w"]]:
    """Unit normals by central differences of grid neighbours, oriented towards the camera.

    A normal is valid where the cell and its four neighbours hold readings and no neighbour's depth
    differs from the cell's by more than `max_jump_rel` of it: a jump means the differences straddle
    an occlusion edge and the cross product would describe no surface. The outer ring is invalid.
    """
    p = jnp.pad(points, ((0, 0), (1, 1), (1, 1)))
    m = jnp.pad(valid, ((1, 1), (1, 1)))
    right, left = p[:, 1:-1, 2:], p[:, 1:-1, :-2]
    down, up = p[:, 2:, 1:-1], p[:, :-2, 1:-1]
    du = right - left
    dv = down - up
    n = jnp.stack(
        [
            du[1] * dv[2] - du[2] * dv[1],
            du[2] * dv[0] - du[0] * dv[2],
            du[0] * dv[1] - du[1] * dv[0],
        ]
    )
    norm2 = jnp.sum(n * n, axis=0)
    z = points[2]
    jump = max_jump_rel * z
    ok = (
        valid
        & m[1:-1, 2:]
        & m[1:-1, :-2]
        & m[2:, 1:-1]
        & m[:-2, 1:-1]
        & (jnp.abs(right[2] - z) <= jump)
        & (jnp.abs(left[2] - z) <= jump)
        & (jnp.abs(down[2] - z) <= jump)
        & (jnp.abs(up[2] - z) <= jump)
        & (norm2 > 0)
    )
    inv = jnp.where(ok, 1.0 / jnp.sqrt(jnp.where(ok, norm2, 1.0)), 0.0).astype(points.dtype)
    # Facing the camera means n . p < 0; flip the ones the cross product's handedness got wrong.
    facing = jnp.sum(n * points, axis=0)
    inv = jnp.where(facing > 0, -inv, inv)
    return n * inv[None], ok
