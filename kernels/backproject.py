"""Robust wrist depth and back-projection to camera coordinates (OpenCV pinhole, DESIGN.md §3).

The wrist keypoint often lands on a depth hole (0), on the hand's silhouette edge, or just past
the hand on the background. So the depth is not read at one pixel but from a small static window
around it (default 9x9), by a "nearest cluster" statistic:

1. keep readings that are inside the image, finite and within ``[z_min, z_max]`` metres;
2. take a low quantile ``q`` (default 0.25) of them: the near surface, which is the hand when
   the window straddles its edge, and robust to a few spurious near readings;
3. return the median of the readings within ``band`` metres (default 0.04, about a wrist's
   thickness) of that quantile.

The frame is invalid when the keypoint is missing or off the image, or when fewer than
``min_valid`` readings survive step 1. Back-projection uses the sub-pixel keypoint:
``X = (u - cx) z / fx``, ``Y = (v - cy) z / fy``, ``Z = z``; `project` is its inverse.
Intrinsics travel as an array ``[fx, fy, cx, cy]`` so clips with different cameras share a
compiled kernel. The output dtype follows ``uv``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from egoloc_jax.kernels._types import Array, Bool, Float, Shaped

__all__ = [
    "WristSample",
    "backproject",
    "backproject_clips",
    "backproject_frames",
    "project",
    "robust_depth",
    "wrist_point",
]


class WristSample(NamedTuple):
    """One frame's wrist: camera point (metres), the depth used, and whether it is valid."""

    xyz: Float[Array, 3]
    depth: Float[Array, ""]
    valid: Bool[Array, ""]


def backproject(
    uv: Float[Array, 2], z: Float[Array, ""], intrinsics: Float[Array, 4]
) -> Float[Array, 3]:
    """Pixel ``(u, v)`` at depth ``z`` to camera ``(X, Y, Z)``."""
    fx, fy, cx, cy = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]
    return jnp.stack([(uv[0] - cx) * z / fx, (uv[1] - cy) * z / fy, z])


def project(xyz: Float[Array, 3], intrinsics: Float[Array, 4]) -> Float[Array, 2]:
    """Camera point to pixel ``(u, v)``; the inverse of `backproject` for ``Z > 0``."""
    fx, fy, cx, cy = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]
    return jnp.stack([fx * xyz[0] / xyz[2] + cx, fy * xyz[1] / xyz[2] + cy])


def robust_depth(
    depth: Shaped[Array, "H W"],
    uv: Float[Array, 2],
    *,
    window: int = 9,
    depth_scale: float = 1.0,
    z_min: float = 0.1,
    z_max: float = 10.0,
    quantile: float = 0.25,
    band: float = 0.04,
    min_valid: int = 3,
) -> tuple[Float[Array, ""], Bool[Array, ""]]:
    """Nearest-cluster depth (metres) in a ``window x window`` patch around ``uv``."""
    if window < 1 or window % 2 == 0:
        raise ValueError(f"robust_depth: window: must be a positive odd int, got {window!r}")
    dtype = uv.dtype
    h_img, w_img = depth.shape
    half = window // 2
    u0 = jnp.round(uv[0]).astype(jnp.int32)
    v0 = jnp.round(uv[1]).astype(jnp.int32)
    off = jnp.arange(-half, half + 1, dtype=jnp.int32)
    rows = v0 + off[:, None]
    cols = u0 + off[None, :]
    inside = (rows >= 0) & (rows < h_img) & (cols >= 0) & (cols < w_img)
    z = depth[jnp.clip(rows, 0, h_img - 1), jnp.clip(cols, 0, w_img - 1)].astype(dtype)
    z = (z * jnp.asarray(depth_scale, dtype)).reshape(-1)
    ok = inside.reshape(-1) & jnp.isfinite(z) & (z >= z_min) & (z <= z_max)
    n_ok = jnp.sum(ok)
    zs = jnp.sort(jnp.where(ok, z, jnp.inf))
    q_idx = jnp.floor(quantile * jnp.maximum(n_ok - 1, 0)).astype(jnp.int32)
    zq = zs[q_idx]
    in_band = ok & (jnp.abs(z - zq) <= band)
    n_band = jnp.sum(in_band)
    zb = jnp.sort(jnp.where(in_band, z, jnp.inf))
    lo = zb[jnp.maximum((n_band - 1) // 2, 0)]
    hi = zb[jnp.maximum(n_band // 2, 0)]
    med = 0.5 * (lo + hi)
    center_in = (u0 >= 0) & (u0 < w_img) & (v0 >= 0) & (v0 < h_img)
    valid = center_in & (n_ok >= min_valid) & (n_band >= 1) & jnp.all(jnp.isfinite(uv))
    return jnp.where(valid, med, jnp.zeros((), dtype)), valid


def wrist_point(
    depth: Shaped[Array, "H W"],
    uv: Float[Array, 2],
    uv_valid: Bool[Array, ""],
    intrinsics: Float[Array, 4],
    *,
    window: int = 9,
    depth_scale: float = 1.0,
    z_min: float = 0.1,
    z_max: float = 10.0,
    quantile: float = 0.25,
    band: float = 0.04,
    min_valid: int = 3,
) -> WristSample:
    """Robust depth at the wrist keypoint, back-projected; invalid frames give zeros."""
    uv = jnp.asarray(uv)
    if not jnp.issubdtype(uv.dtype, jnp.floating):
        uv = uv.astype(jnp.float32)
    uv_safe = jnp.where(uv_valid, uv, 0)
    z, ok = robust_depth(
        depth,
        uv_safe,
        window=window,
        depth_scale=depth_scale,
        z_min=z_min,
        z_max=z_max,
        quantile=quantile,
        band=band,
        min_valid=min_valid,
    )
    valid = ok & uv_valid
    xyz = backproject(uv_safe, z, jnp.asarray(intrinsics, uv.dtype))
    return WristSample(xyz=jnp.where(valid, xyz, 0), depth=jnp.where(valid, z, 0), valid=valid)


def backproject_frames(
    depth: Shaped[Array, "T H W"],
    uv: Float[Array, "T 2"],
    uv_valid: Bool[Array, " T"],
    intrinsics: Float[Array, 4],
    **static: float | int,
) -> WristSample:
    """`wrist_point` over the frames of one clip (keyword options as for `wrist_point`)."""
    return jax.vmap(lambda d, p, m: wrist_point(d, p, m, intrinsics, **static))(depth, uv, uv_valid)


def backproject_clips(
    depth: Shaped[Array, "B T H W"],
    uv: Float[Array, "B T 2"],
    uv_valid: Bool[Array, "B T"],
    intrinsics: Float[Array, "B 4"],
    **static: float | int,
) -> WristSample:
    """`backproject_frames` over a batch of clips."""
    return jax.vmap(lambda d, p, m, k: backproject_frames(d, p, m, k, **static))(
        depth, uv, uv_valid, intrinsics
    )
