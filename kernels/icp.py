"""Projective point-to-plane ICP between two depth frames, coarse to fine, with a status per pair.

Convention: the source is frame t, the target is frame t-1 (or a keyframe), and the result T_rel maps
source camera coordinates into target camera coordinates: p_target = T_rel @ p_source.

Data association is projective: a source grid point, moved by the current estimate, is projected
into the target image and paired with the target grid cell it lands in (point and normal). The
point-to-plane metric forgives the up-to-half-a-cell offset along the surface. Each Gauss-Newton step
solves damped 6x6 normal equations of a left increment T <- exp(xi) T, with Huber weights on the
residual and rejection by distance and normal angle. Iteration counts are static (lax.fori_loop), so
the kernel never retraces per pair; trouble is returned in `IcpStatus`, never raised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
from egoloc_jax.kernels.normals import backproject_grid, grid_normals, grid_offset
from egoloc_jax.kernels.se3 import orthonormalize, se3_exp
from jaxtyping import Array, Bool, Float, Int

__all__ = [
    "FrameMaps",
    "IcpConfig",
    "IcpStatus",
    "icp_batch",
    "icp_pair",
    "prepare_frame",
    "register",
]


@dataclass(frozen=True)
class IcpConfig:
    """Static ICP settings (hashable: pass as a static keyword argument to jit).

    levels: (stride, iterations, max_dist_m) from coarse to fine. Distances are the rejection radius
    of a pair of points at that level: wide at the coarse level to catch the motion, tight at the fine
    one to keep outliers out.

    prior_trans, prior_rot: weight of a Gaussian prior that pulls the pose toward a prior mean
    (by default the initial guess), per inlier, in the units of the point-to-plane normal
    equations. A desk and a wall constrain only the translation across them; along their
    intersection the data say nothing and projective association lets the estimate slide there
    by centimetres a pair. The prior fixes only such weak directions: a direction seen by the
    data has an eigenvalue of order the inlier count, far above the prior's. Off (0) for a
    lone pair; EgomotionConfig turns it on, with "no motion since the last frame" as the mean.

    loss: "huber" (weights min(1, huber_delta_m / |r|)) or "tukey": biweight
    (1 - (r / c)^2)^2 with c = tukey_c * sigma, sigma re-estimated at every Gauss-Newton step as
    1.4826 times the median |residual| of the gated pairs (floored at scale_floor_m). Huber's
    weight never reaches zero, so a large surface that moves on its own (a door being opened)
    still pulls the camera, and most where the static scene leaves a direction unconstrained;
    the biweight gives such pairs no weight once their residual is a few noise scales out, and
    the median scale holds while they are less than half of the pairs.

    near_hand_radius_m: source points closer than this to the hand (`prepare_frame`'s
    hand_point) may be on what the hand moves. With it > 0, `register` runs every level without
    them, then the finest level again from that pose with those of them that it already
    explains (residual under near_hand_admit times the median scale of the others, decided once
    at that pose): a moving door is left out, a static desk under the hand is kept. A robust
    loss alone cannot do this where the moved surface is the only one that constrains some
    direction (a door swinging across a floor and a wall, which leave the slide along their
    intersection free): it outvotes the few static points that see that direction. 0 turns
    this off. A pair is near the hand if either end is (near_hand_target: the keyframe's end
    too, since a static point landing where the keyframe saw the moved object is as wrong);
    near_hand_verify=False leaves them out for good. A strict admission (1 sigma) matters:
    a looser one lets the slowly moving part of a door back in, and its drag accumulates
    over keyframes (a door clip: 2 sigma doubled the peak error of 1 sigma).
    """

    levels: tuple[tuple[int, int, float], ...] = ((8, 4, 0.10), (4, 4, 0.03))
    max_angle_deg: float = 30.0
    huber_delta_m: float = 0.01
    loss: str = "huber"
    tukey_c: float = 4.685
    scale_floor_m: float = 0.002
    near_hand_radius_m: float = 0.0
    near_hand_verify: bool = True
    near_hand_admit: float = 1.0
    near_hand_target: bool = True
    max_jump_rel: float = 0.1
    damping: float = 1e-6
    prior_trans: float = 0.0
    prior_rot: float = 0.0
    min_inliers: int = 60
    converge_trans_m: float = 1e-4
    converge_rot_rad: float = 1e-4

    def __post_init__(self) -> None:
        if not self.levels:
            raise ValueError("IcpConfig.levels: at least one level is needed")
        for stride, iters, dist in self.levels:
            if int(stride) < 1 or int(iters) < 1 or not dist > 0:
                raise ValueError(f"IcpConfig.levels: bad level {(stride, iters, dist)}")
        if self.loss not in ("huber", "tukey"):
            raise ValueError(f"IcpConfig.loss: must be 'huber' or 'tukey', got {self.loss!r}")
        if not (self.tukey_c > 0 and self.scale_floor_m > 0):
            raise ValueError("IcpConfig.tukey_c, scale_floor_m: must be positive")
        if not self.near_hand_radius_m >= 0:
            raise ValueError("IcpConfig.near_hand_radius_m: must be >= 0")


class IcpStatus(NamedTuple):
    """Per-pair outcome, measured at the last Gauss-Newton step of the finest level.

    valid: the pair was real input (False for padding). failed: too few inliers or a singular
    system, in which case the returned pose is the initial guess. converged: the last update was
    below the convergence thresholds. inlier_ratio: inliers over valid source points.
    rms: root-mean-square point-to-plane residual of the inliers, metres.
    """

    valid: Bool[Array, ...]
    failed: Bool[Array, ...]
    converged: Bool[Array, ...]
    num_inliers: Int[Array, ...]
    inlier_ratio: Float[Array, ...]
    rms: Float[Array, ...]


class FrameMaps(NamedTuple):
    """A frame prepared for registration: its masked full-resolution depth (where target points are
    read, so that association adds no sampling offset), and per level of the grid a
    (points, normals, valid, near, table) set; near marks the points within
    IcpConfig.near_hand_radius_m of the hand, and table holds one row per grid cell (normal x,
    y, z, valid, near) so that association fetches what it needs of a target cell in one gather.

    `register` reads the source's points, normals, valid and near, and the target's depth and
    tables; a stack of FrameMaps (every field with a leading frame axis) is a valid target with
    `target_index`.
    """

    depth: Float[Array, "H W"]
    points: tuple[Float[Array, "3 h w"], ...]
    normals: tuple[Float[Array, "3 h w"], ...]
    valid: tuple[Bool[Array, "h w"], ...]
    near: tuple[Bool[Array, "h w"], ...]
    table: tuple[Float[Array, "hw 5"], ...]


def prepare_frame(
    depth: Float[Array, "H W"],
    intrinsics: Float[Array, " 4"],
    exclude: Bool[Array, "H W"] | None = None,
    hand_point: Float[Array, " 3"] | None = None,
    hand_valid: Bool[Array, ""] | None = None,
    *,
    config: IcpConfig = IcpConfig(),
) -> FrameMaps:
    """Vertex and normal maps of one frame at every level; excluded pixels count as no reading.

    hand_point: the hand (wrist) in this frame's camera coordinates, metres; with hand_valid
    and config.near_hand_radius_m > 0 it marks the near-hand points (none without it).
    """
    # One pass over the full-resolution image: excluded pixels, holes and non-finite readings
    # all become 0 ("no reading"), which is all that the grid and the association look at.
    reading = jnp.isfinite(depth) & (depth > 0)
    if exclude is not None:
        reading = reading & ~exclude
    z = jnp.where(reading, depth, jnp.zeros_like(depth))
    radius = config.near_hand_radius_m
    use_near = radius > 0 and hand_point is not None
    pts, nrm, val, near, table = [], [], [], [], []
    for stride, _, _ in config.levels:
        p, v = backproject_grid(z, intrinsics, stride=stride)
        n, nv = grid_normals(p, v, max_jump_rel=config.max_jump_rel)
        pts.append(p)
        nrm.append(n)
        val.append(nv)
        if use_near:
            c = jnp.asarray(hand_point, p.dtype)
            d2 = jnp.sum((p - c[:, None, None]) ** 2, axis=0)
            ok = jnp.ones((), bool) if hand_valid is None else jnp.asarray(hand_valid, bool)
            nr = nv & ok & (d2 < radius * radius)
        else:
            nr = jnp.zeros_like(nv)
        near.append(nr)
        rows = [n[0], n[1], n[2], nv.astype(p.dtype), nr.astype(p.dtype)]
        table.append(jnp.stack([r.reshape(-1) for r in rows], axis=-1))
    return FrameMaps(z, tuple(pts), tuple(nrm), tuple(val), tuple(near), tuple(table))


class _Stats(NamedTuple):
    update_t: Array
    update_r: Array
    count: Array
    sum_r2: Array
    ok: Array


_SCALE_BISECTIONS = 10


def _median_abs(absr: Float[Array, " N"], mask: Bool[Array, " N"], hi: float) -> Float[Array, ""]:
    """Median of ``absr[mask]``, known to lie in [0, hi], by bisection on the value.

    Gated residuals never exceed the gate, so a fixed number of counting passes over a fixed
    interval resolves the median to ``hi * 2**-10`` (tens of micrometres) with no sort.
    """
    half = 0.5 * jnp.sum(mask)

    def body(_: int, bounds: tuple[Array, Array]) -> tuple[Array, Array]:
        a, b = bounds
        mid = 0.5 * (a + b)
        enough = jnp.sum(mask & (absr <= mid)) >= half
        return jnp.where(enough, a, mid), jnp.where(enough, mid, b)

    zero = jnp.zeros((), absr.dtype)
    _, b = jax.lax.fori_loop(0, _SCALE_BISECTIONS, body, (zero, zero + hi))
    return b


def _level(
    t_init: Float[Array, "4 4"],
    t_prior: Float[Array, "4 4"],
    src_p: Float[Array, "3 h w"],
    src_n: Float[Array, "3 h w"],
    src_v: Bool[Array, "h w"],
    src_near: Bool[Array, "h w"],
    tgt_z: Float[Array, " P"],
    tgt_rows: Float[Array, "C 5"],
    pix_base: Int[Array, ""],
    cell_base: Int[Array, ""],
    intrinsics: Float[Array, " 4"],
    *,
    image_shape: tuple[int, int],
    grid_shape: tuple[int, int],
    stride: int,
    iterations: int,
    max_dist: float,
    near_mode: str,
    config: IcpConfig,
) -> tuple[Float[Array, "4 4"], _Stats]:
    """Gauss-Newton steps at one level. near_mode says what the near-hand points do: "use" (as
    any other), "exclude" (no part), or "verify" (a part only where, at t_init, their residual is
    within the biweight's reach of the scale of the other points; decided once, then fixed)."""
    dtype = src_p.dtype
    h, w = grid_shape
    big_h, big_w = image_shape
    off = grid_offset(stride)
    px, py, pz = (src_p[k].reshape(-1) for k in range(3))
    nsx, nsy, nsz = (src_n[k].reshape(-1) for k in range(3))
    sv = src_v.reshape(-1)
    src_near_flat = src_near.reshape(-1)
    # The target point comes from the full-resolution pixel, its normal from the nearest grid
    # cell: one row gather of the cell's table fetches its normal, validity and nearness to the
    # hand together. The bases place a frame inside a stack of frames (0 for a lone frame).
    fx, fy, cx, cy = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]
    cos_max = math.cos(math.radians(config.max_angle_deg))
    delta = config.huber_delta_m
    eps = jnp.finfo(dtype).eps
    r_p = t_prior[:3, :3]
    t_p = t_prior[:3, 3]
    prior_diag = jnp.asarray([config.prior_trans] * 3 + [config.prior_rot] * 3, dtype)

    def associate(t_cur: Array) -> tuple[Array, Array, Array, Array, Array]:
        """Residuals, the gate, the pairs with an end near the hand, and the moved points and
        target normals the residuals came from."""
        r = t_cur[:3, :3]
        tr = t_cur[:3, 3]
        qx = r[0, 0] * px + r[0, 1] * py + r[0, 2] * pz + tr[0]
        qy = r[1, 0] * px + r[1, 1] * py + r[1, 2] * pz + tr[1]
        qz = r[2, 0] * px + r[2, 1] * py + r[2, 2] * pz + tr[2]
        front = qz > eps
        inv_z = 1.0 / jnp.where(front, qz, 1.0)
        pu = jnp.round(fx * qx * inv_z + cx)
        pv = jnp.round(fy * qy * inv_z + cy)
        inside = front & (pu >= 0) & (pu <= big_w - 1) & (pv >= 0) & (pv <= big_h - 1)
        pix = jnp.where(inside, pv * big_w + pu, 0).astype(jnp.int32) + pix_base
        col = jnp.clip(jnp.round((pu - off) / stride), 0, w - 1)
        row = jnp.clip(jnp.round((pv - off) / stride), 0, h - 1)
        cell = jnp.where(inside, row * w + col, 0).astype(jnp.int32) + cell_base
        g = jnp.take(tgt_rows, cell, axis=0, mode="clip")
        nx, ny, nz, tv, tn = (g[:, k] for k in range(5))
        sz = jnp.take(tgt_z, pix, mode="clip")
        sx = (pu - cx) / fx * sz
        sy = (pv - cy) / fy * sz
        tv = jnp.where(sz > 0, tv, 0.0)
        dx, dy, dz = qx - sx, qy - sy, qz - sz
        res = nx * dx + ny * dy + nz * dz
        dist2 = dx * dx + dy * dy + dz * dz
        rnx = r[0, 0] * nsx + r[0, 1] * nsy + r[0, 2] * nsz
        rny = r[1, 0] * nsx + r[1, 1] * nsy + r[1, 2] * nsz
        rnz = r[2, 0] * nsx + r[2, 1] * nsy + r[2, 2] * nsz
        compat = rnx * nx + rny * ny + rnz * nz >= cos_max
        mask = sv & inside & (tv > 0.5) & (dist2 <= max_dist * max_dist) & compat
        # A pair is near the hand if either end is: a static point landing where the keyframe
        # saw the moved object is as wrong as a point on the object itself.
        near = src_near_flat | (inside & (tn > 0.5)) if config.near_hand_target else src_near_flat
        return res, mask, near, jnp.stack([qx, qy, qz]), jnp.stack([nx, ny, nz])

    def scale(absr: Array, mask: Array) -> Array:
        return jnp.maximum(1.4826 * _median_abs(absr, mask, max_dist), config.scale_floor_m)

    admitted = jnp.ones_like(src_near_flat)
    if near_mode == "verify":
        # Points near the hand may belong to what it moves (a door, a drawer, a carried cup):
        # they join only where the pose of the rest of the scene already explains them.
        res0, mask0, near0, _, _ = associate(t_init)
        abs0 = jnp.abs(res0)
        admitted = ~near0 | (abs0 < config.near_hand_admit * scale(abs0, mask0 & ~near0))

    def step(_: int, carry: tuple[Array, _Stats]) -> tuple[Array, _Stats]:
        t_cur, _stats = carry
        r = t_cur[:3, :3]
        tr = t_cur[:3, 3]
        res, mask, near, q, n = associate(t_cur)
        if near_mode == "exclude":
            mask = mask & ~near
        elif near_mode == "verify":
            mask = mask & admitted
        qx, qy, qz = q[0], q[1], q[2]
        nx, ny, nz = n[0], n[1], n[2]
        absr = jnp.abs(res)
        if config.loss == "tukey":
            u = absr / (config.tukey_c * scale(absr, mask))
            wt = jnp.where(mask & (u < 1.0), (1.0 - u * u) ** 2, 0.0)
        else:
            wt = jnp.where(mask, jnp.where(absr <= delta, 1.0, delta / jnp.maximum(absr, eps)), 0.0)
        wt = wt.astype(dtype)
        # Jacobian of the residual w.r.t. a left increment (v, w): [n, q x n].
        jac = jnp.stack([nx, ny, nz, qy * nz - qz * ny, qz * nx - qx * nz, qx * ny - qy * nx])
        jw = jac * wt[None]
        a = jw @ jac.T
        b = jw @ res
        count = jnp.sum(mask, dtype=jnp.int32)
        lam = config.damping * (jnp.trace(a) / 6.0) + eps
        # Prior residual in left-increment coordinates: T_cur T_prior^-1 ~ exp(d).
        m = r @ r_p.T
        d = jnp.concatenate(
            [
                tr - m @ t_p,
                0.5 * jnp.stack([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]),
            ]
        )
        lam_p = prior_diag * count.astype(dtype)
        a = a + jnp.diag(lam_p)
        b = b + lam_p * d
        xi = -jnp.linalg.solve(a + lam * jnp.eye(6, dtype=dtype), b)
        ok = (count >= config.min_inliers) & jnp.all(jnp.isfinite(xi))
        xi = jnp.where(ok, xi, jnp.zeros_like(xi))
        t_new = se3_exp(xi) @ t_cur
        stats = _Stats(
            update_t=jnp.linalg.norm(xi[:3]),
            update_r=jnp.linalg.norm(xi[3:]),
            count=count,
            sum_r2=jnp.sum(jnp.where(mask, res * res, 0.0)),
            ok=ok,
        )
        return t_new, stats

    zero = jnp.zeros((), dtype)
    init_stats = _Stats(zero, zero, jnp.zeros((), jnp.int32), zero, jnp.zeros((), bool))
    return jax.lax.fori_loop(0, iterations, step, (t_init, init_stats))


def register(
    source: FrameMaps,
    target: FrameMaps,
    intrinsics: Float[Array, " 4"],
    init: Float[Array, "4 4"] | None = None,
    prior: Float[Array, "4 4"] | None = None,
    *,
    config: IcpConfig = IcpConfig(),
    target_index: Int[Array, ""] | None = None,
) -> tuple[Float[Array, "4 4"], IcpStatus]:
    """T_rel (source camera -> target camera) of two prepared frames, and its status.

    `prior` is the mean of the motion prior (IcpConfig.prior_trans); it defaults to `init`.
    target_index: `target` is a stack of frames (a leading frame axis on every field) and the
    target is its frame at this index, read in place: a scan over a clip then gathers only the
    cells that association visits, never a copy of the keyframe's maps.
    """
    dtype = source.points[0].dtype
    t0 = jnp.eye(4, dtype=dtype) if init is None else orthonormalize(init.astype(dtype))
    t_prior = t0 if prior is None else orthonormalize(prior.astype(dtype))
    image_shape = target.depth.shape[-2:]
    tgt_z = target.depth.reshape(-1)
    index = jnp.asarray(0 if target_index is None else target_index, jnp.int32)
    verify = config.near_hand_radius_m > 0
    # Without the near-hand points at every level first, then the finest level again with those
    # of them that the pose so found explains (IcpConfig.near_hand_radius_m).
    schedule = [(li, "exclude" if verify else "use") for li in range(len(config.levels))]
    if verify and config.near_hand_verify:
        schedule.append((len(config.levels) - 1, "verify"))
    t_cur = t0
    stats = None
    for li, near_mode in schedule:
        stride, iters, max_dist = config.levels[li]
        grid = source.valid[li].shape
        t_cur, stats = _level(
            t_cur,
            t_prior,
            source.points[li],
            source.normals[li],
            source.valid[li],
            source.near[li],
            tgt_z,
            target.table[li].reshape(-1, 5),
            index * (image_shape[0] * image_shape[1]),
            index * (grid[0] * grid[1]),
            intrinsics.astype(dtype),
            image_shape=image_shape,
            grid_shape=grid,
            stride=stride,
            iterations=iters,
            max_dist=max_dist,
            near_mode=near_mode,
            config=config,
        )
    assert stats is not None  # levels is non-empty by IcpConfig's check
    failed = ~stats.ok
    t_out = jnp.where(failed, t0, orthonormalize(t_cur))
    # The overlap is measured over the points the last level could use: near-hand points left
    # out are not missing overlap (the keyframe policy would otherwise switch every frame).
    usable = source.valid[-1]
    if schedule[-1][1] == "exclude":
        usable = usable & ~source.near[-1]
    n_src = jnp.sum(usable, dtype=jnp.int32)
    status = IcpStatus(
        valid=jnp.ones((), bool),
        failed=failed,
        converged=(~failed)
        & (stats.update_t < config.converge_trans_m)
        & (stats.update_r < config.converge_rot_rad),
        num_inliers=stats.count,
        inlier_ratio=(stats.count / jnp.maximum(n_src, 1)).astype(dtype),
        rms=jnp.sqrt(stats.sum_r2 / jnp.maximum(stats.count, 1)).astype(dtype),
    )
    return t_out, status


def _check_shapes(fn: str, src: Array, tgt: Array, intr: Array, ndim: int) -> None:
    # Shapes are static, so these checks cost nothing under jit and fail before tracing deeper.
    if jnp.ndim(src) != ndim:
        raise ValueError(f"{fn}: source_depth must have {ndim} axes, got shape {jnp.shape(src)}")
    if jnp.shape(tgt) != jnp.shape(src):
        raise ValueError(
            f"{fn}: target_depth shape {jnp.shape(tgt)} differs from source_depth {jnp.shape(src)}"
        )
    want = (4,) if ndim == 2 else (jnp.shape(src)[0], 4)
    if tuple(jnp.shape(intr)) != want:
        raise ValueError(
            f"{fn}: intrinsics must have shape {want} (fx, fy, cx, cy), got {jnp.shape(intr)}"
        )


def icp_pair(
    source_depth: Float[Array, "H W"],
    target_depth: Float[Array, "H W"],
    intrinsics: Float[Array, " 4"],
    init: Float[Array, "4 4"] | None = None,
    source_exclude: Bool[Array, "H W"] | None = None,
    target_exclude: Bool[Array, "H W"] | None = None,
    source_hand: Float[Array, " 3"] | None = None,
    target_hand: Float[Array, " 3"] | None = None,
    *,
    config: IcpConfig = IcpConfig(),
) -> tuple[Float[Array, "4 4"], IcpStatus]:
    """Register frame t (source) onto frame t-1 (target): T_rel maps t's camera into t-1's.

    Depths in metres (0 = no reading), intrinsics (fx, fy, cx, cy); exclude masks are True where a
    pixel must not take part (the hand). source_hand, target_hand: the hand in each frame's camera
    coordinates, for IcpConfig.near_hand_radius_m. The result's dtype follows the source depth.
    """
    _check_shapes("icp_pair", source_depth, target_depth, intrinsics, 2)
    dtype = source_depth.dtype
    intr = jnp.asarray(intrinsics, dtype)
    src = prepare_frame(source_depth, intr, source_exclude, source_hand, config=config)
    tgt = prepare_frame(
        target_depth.astype(dtype), intr, target_exclude, target_hand, config=config
    )
    return register(src, tgt, intr, init, config=config)


def icp_batch(
    source_depth: Float[Array, "B H W"],
    target_depth: Float[Array, "B H W"],
    intrinsics: Float[Array, "B 4"],
    pair_mask: Bool[Array, " B"] | None = None,
    init: Float[Array, "B 4 4"] | None = None,
    source_exclude: Bool[Array, "B H W"] | None = None,
    target_exclude: Bool[Array, "B H W"] | None = None,
    *,
    config: IcpConfig = IcpConfig(),
) -> tuple[Float[Array, "B 4 4"], IcpStatus]:
    """`icp_pair` over a batch of pairs (from any clips); padded pairs (mask False) give the identity.

    Jit at the call site, e.g. `jax.jit(icp_batch, static_argnames="config")`.
    """
    _check_shapes("icp_batch", source_depth, target_depth, intrinsics, 3)
    b, hh, ww = source_depth.shape
    dtype = source_depth.dtype
    if pair_mask is None:
        pair_mask = jnp.ones((b,), bool)
    if init is None:
        init = jnp.broadcast_to(jnp.eye(4, dtype=dtype), (b, 4, 4))
    if source_exclude is None:
        source_exclude = jnp.zeros((b, hh, ww), bool)
    if target_exclude is None:
        target_exclude = jnp.zeros((b, hh, ww), bool)

    def one(sd, td, k, m, t0, se, te):
        t_rel, st = icp_pair(sd, td, k, t0, se, te, config=config)
        eye = jnp.eye(4, dtype=dtype)
        st = st._replace(
            valid=m,
            failed=st.failed & m,
            converged=st.converged & m,
            num_inliers=st.num_inliers * m,
        )
        return jnp.where(m, t_rel, eye), st

    return jax.vmap(one)(
        source_depth, target_depth, intrinsics, pair_mask, init, source_exclude, target_exclude
    )
