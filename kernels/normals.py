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
    # Differences are taken on the interior by plain slices of each plane and the result padded
    # once: padding the stacked [3, h, w] input first made XLA's CPU backend about 1.5 times slower.
    x, y, z = points[0], points[1], points[2]
    h, w = z.shape

    def at(a: Array, di: int, dj: int) -> Array:
        return a[1 + di : h - 1 + di, 1 + dj : w - 1 + dj]

    dux, duy, duz = (at(a, 0, 1) - at(a, 0, -1) for a in (x, y, z))
    dvx, dvy, dvz = (at(a, 1, 0) - at(a, -1, 0) for a in (x, y, z))
    nx = duy * dvz - duz * dvy
    ny = duz * dvx - dux * dvz
    nz = dux * dvy - duy * dvx
    norm2 = nx * nx + ny * ny + nz * nz
    zc = at(z, 0, 0)
    jump = max_jump_rel * zc
    ok = at(valid, 0, 0) & (norm2 > 0)
    for di, dj in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        ok = ok & at(valid, di, dj) & (jnp.abs(at(z, di, dj) - zc) <= jump)
    inv = jnp.where(ok, 1.0 / jnp.sqrt(jnp.where(ok, norm2, 1.0)), 0.0).astype(points.dtype)
    # Facing the camera means n . p < 0; flip the ones the cross product's handedness got wrong.
    facing = nx * at(x, 0, 0) + ny * at(y, 0, 0) + nz * zc
    inv = jnp.where(facing > 0, -inv, inv)
    n = jnp.stack([nx * inv, ny * inv, nz * inv])
    return jnp.pad(n, ((0, 0), (1, 1), (1, 1))), jnp.pad(ok, ((1, 1), (1, 1)))
