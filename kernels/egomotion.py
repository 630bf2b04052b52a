"""Camera egomotion of a depth clip: frame-to-keyframe ICP chained to frame 0 in one lax.scan.

Each frame t is registered against the current keyframe (not against frame t-1), starting from a
constant-velocity prediction, so that error accumulates once per keyframe rather than once per
frame. A frame becomes the new keyframe every `keyframe_every` frames, or sooner when its overlap
with the keyframe (inlier ratio) drops, or when its registration failed. A failed pair keeps the
prediction and is counted in the clip status (an empty frame never becomes a keyframe); nothing
raises inside jit.

poses[t] maps frame t's camera coordinates into frame 0's (DESIGN.md section 3); poses[0] = I.
Frames at or past the clip's valid length hold the last valid pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import jax
import jax.numpy as jnp
from egoloc_jax.kernels.icp import IcpConfig, IcpStatus, prepare_frame, register
from egoloc_jax.kernels.se3 import compose, invert, orthonormalize
from jaxtyping import Array, Bool, Float, Int

__all__ = [
    "ClipStatus",
    "EgomotionConfig",
    "EgomotionResult",
    "egomotion_batch",
    "egomotion_clip",
]


def _default_icp() -> IcpConfig:
    # A weak translation prior toward the last pose: on the DeskTIL-like corpus (desk and wall
    # planes, 5 fps) it took the mean final drift from about 250 mm to about 3 mm (IcpConfig).
    # With the prior, 3 + 3 iterations drift as little as 4 + 4 there, for about 15% less time.
    # The biweight and the near-hand check keep a door or drawer that the hand moves from
    # dragging the camera: on 4 ManiTIL-like door clips the final drift went from 190-370 mm to
    # 11-24 mm (0.45 m covers a 0.4 m door from its handle).
    return IcpConfig(
        levels=((8, 3, 0.10), (4, 3, 0.03)),
        prior_trans=0.003,
        loss="tukey",
        near_hand_radius_m=0.45,
        near_hand_admit=1.0,
    )


@dataclass(frozen=True)
class EgomotionConfig:
    """Static settings of the egomotion scan (hashable: a static jit argument)."""

    icp: IcpConfig = field(default_factory=_default_icp)
    keyframe_every: int = 10
    keyframe_min_inlier_ratio: float = 0.6
    constant_velocity: bool = True
    max_failed_ratio: float = 0.2

    def __post_init__(self) -> None:
        if int(self.keyframe_every) < 1:
            raise ValueError("EgomotionConfig.keyframe_every: must be at least 1")


class ClipStatus(NamedTuple):
    """Outcome of one clip: ok unless more than max_failed_ratio of its pairs failed."""

    ok: Bool[Array, ...]
    num_pairs: Int[Array, ...]
    num_failed: Int[Array, ...]
    num_keyframes: Int[Array, ...]
    mean_rms: Float[Array, ...]


class EgomotionResult(NamedTuple):
    """poses [T, 4, 4]; pair_status[t] describes frame t's registration (t = 0 is not a pair);
    keyframe[t] is the frame that t was registered against (-1 for frame 0 and padding)."""

    poses: Float[Array, "T 4 4"]
    pair_status: IcpStatus
    keyframe: Int[Array, " T"]
    status: ClipStatus


def egomotion_clip(
    depth: Float[Array, "T H W"],
    intrinsics: Float[Array, " 4"],
    length: Int[Array, ""] | int | None = None,
    exclude: Bool[Array, "T H W"] | None = None,
    hand_points: Float[Array, "T 3"] | None = None,
    hand_valid: Bool[Array, " T"] | None = None,
    *,
    config: EgomotionConfig = EgomotionConfig(),
) -> EgomotionResult:
    """Poses of one clip's depth stack (padded to a bucket; `length` frames are real).

    hand_points: the wrist in each frame's camera coordinates (metres), valid where hand_valid;
    the points near it are verified before they count (IcpConfig.near_hand_radius_m).
    """
    if jnp.ndim(depth) != 3 or depth.shape[0] < 1:
        raise ValueError(f"egomotion_clip: depth must have shape [T, H, W], got {jnp.shape(depth)}")
    if tuple(jnp.shape(intrinsics)) != (4,):
        raise ValueError(
            f"egomotion_clip: intrinsics must have shape (4,) (fx, fy, cx, cy), got {jnp.shape(intrinsics)}"
        )
    if exclude is not None and jnp.shape(exclude) != jnp.shape(depth):
        raise ValueError(
            f"egomotion_clip: exclude shape {jnp.shape(exclude)} differs from depth {jnp.shape(depth)}"
        )
    num_frames = depth.shape[0]
    dtype = depth.dtype
    intr = jnp.asarray(intrinsics, dtype)
    length = jnp.asarray(num_frames if length is None else length, jnp.int32)
    if exclude is None:
        exclude = jnp.zeros(depth.shape, bool)
    if hand_points is None:
        hand_points = jnp.zeros((num_frames, 3), dtype)
        hand_valid = jnp.zeros((num_frames,), bool)
    elif hand_valid is None:
        hand_valid = jnp.ones((num_frames,), bool)
    if jnp.shape(hand_points) != (num_frames, 3) or jnp.shape(hand_valid) != (num_frames,):
        raise ValueError(
            f"egomotion_clip: hand_points {jnp.shape(hand_points)} and hand_valid "
            f"{jnp.shape(hand_valid)} must be [{num_frames}, 3] and [{num_frames}]"
        )
    cfg = config.icp
    eye = jnp.eye(4, dtype=dtype)
    # Every frame's maps at once, outside the scan: vectorised over T, and the scan then carries
    # only the keyframe's index, not a copy of its maps.
    frames = jax.vmap(lambda d, e, c, v: prepare_frame(d, intr, e, c, v, config=cfg))(
        depth, exclude, hand_points.astype(dtype), hand_valid
    )

    def step(carry, xs):
        kf_idx, kf_pose, prev_pose, vel, since = carry
        frame, t = xs
        pred = compose(prev_pose, vel) if config.constant_velocity else prev_pose
        kf_inv = invert(kf_pose)
        # The prior mean is "no motion since the last frame": in a direction the scene leaves
        # unconstrained, a constant-velocity prior would repeat a slide every frame. The keyframe
        # is read inside the stack of every frame's maps: copying its maps out every step cost
        # more than its registration's gathers.
        t_kf, st = register(
            frame,
            frames,
            intr,
            compose(kf_inv, pred),
            compose(kf_inv, prev_pose),
            config=cfg,
            target_index=kf_idx,
        )
        live = t < length
        pose = jnp.where(live, orthonormalize(compose(kf_pose, t_kf)), prev_pose)
        # After a failure the velocity is unknown: predict no motion rather than repeat a guess.
        new_vel = jnp.where(live & ~st.failed, compose(invert(prev_pose), pose), eye)
        new_vel = jnp.where(live, new_vel, vel)
        # A frame too empty to be registered against (a dropped frame, a covered lens) is never
        # made the keyframe: the next frames go on registering against the last good one.
        usable = jnp.sum(frame.valid[-1], dtype=jnp.int32) >= 2 * cfg.min_inliers
        switch = (
            live
            & usable
            & (
                (since + 1 >= config.keyframe_every)
                | (st.inlier_ratio < config.keyframe_min_inlier_ratio)
                | st.failed
            )
        )
        kf_pose = jnp.where(switch, pose, kf_pose)
        out_kf = jnp.where(live, kf_idx, -1)
        kf_idx = jnp.where(switch, t, kf_idx)
        since = jnp.where(switch, 0, since + live.astype(jnp.int32))
        st = st._replace(
            valid=live,
            failed=st.failed & live,
            converged=st.converged & live,
            num_inliers=jnp.where(live, st.num_inliers, 0),
        )
        return (kf_idx, kf_pose, pose, new_vel, since), (pose, st, out_kf, switch)

    carry0 = (jnp.zeros((), jnp.int32), eye, eye, eye, jnp.zeros((), jnp.int32))
    ts = jnp.arange(1, num_frames, dtype=jnp.int32)
    # A source is read only for its grid (points, normals, validity, nearness): the scan's slices
    # leave out the full-resolution depth and the target tables.
    rest = jax.tree.map(lambda a: a[1:], frames._replace(depth=None, table=None))
    _, (poses, st, kf_of, switched) = jax.lax.scan(step, carry0, (rest, ts))

    def with_first(first_val, rest):
        return jnp.concatenate([jnp.asarray(first_val, rest.dtype)[None], rest], axis=0)

    zero = jnp.zeros((), dtype)
    st0 = IcpStatus(
        valid=jnp.zeros((), bool),
        failed=jnp.zeros((), bool),
        converged=jnp.zeros((), bool),
        num_inliers=jnp.zeros((), jnp.int32),
        inlier_ratio=zero,
        rms=zero,
    )
    pair_status = jax.tree.map(with_first, st0, st)
    poses = jnp.concatenate([eye[None], poses], axis=0)
    keyframe = with_first(-1, kf_of)
    num_pairs = jnp.sum(pair_status.valid, dtype=jnp.int32)
    num_failed = jnp.sum(pair_status.failed, dtype=jnp.int32)
    good = pair_status.valid & ~pair_status.failed
    mean_rms = jnp.sum(jnp.where(good, pair_status.rms, 0.0)) / jnp.maximum(jnp.sum(good), 1)
    status = ClipStatus(
        ok=num_failed <= config.max_failed_ratio * jnp.maximum(num_pairs, 1),
        num_pairs=num_pairs,
        num_failed=num_failed,
        num_keyframes=1 + jnp.sum(switched, dtype=jnp.int32),
        mean_rms=mean_rms.astype(dtype),
    )
    return EgomotionResult(poses, pair_status, keyframe, status)


def egomotion_batch(
    depth: Float[Array, "B T H W"],
    intrinsics: Float[Array, "B 4"],
    lengths: Int[Array, " B"],
    exclude: Bool[Array, "B T H W"] | None = None,
    hand_points: Float[Array, "B T 3"] | None = None,
    hand_valid: Bool[Array, "B T"] | None = None,
    *,
    config: EgomotionConfig = EgomotionConfig(),
) -> EgomotionResult:
    """`egomotion_clip` vmapped over a bucket of clips. Jit at the call site, e.g.
    `jax.jit(egomotion_batch, static_argnames="config")`."""
    if exclude is None:
        exclude = jnp.zeros(depth.shape, bool)
    b, t = depth.shape[:2]
    if hand_points is None:
        hand_points = jnp.zeros((b, t, 3), depth.dtype)
        hand_valid = jnp.zeros((b, t), bool)
    elif hand_valid is None:
        hand_valid = jnp.ones((b, t), bool)
    return jax.vmap(lambda d, k, n, e, c, v: egomotion_clip(d, k, n, e, c, v, config=config))(
        depth, intrinsics, lengths, exclude, hand_points, hand_valid
    )
