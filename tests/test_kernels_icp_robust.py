"""Robust registration when something near the hand moves: the biweight loss, its median scale,
and the near-hand points that join only once the rest of the scene explains them."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _depth_scenes import (
    DESK_AND_WALL,
    Noise,
    base_camera_pose,
    default_intrinsics,
    pose_errors,
    render_depth,
)
from egoloc_jax.kernels.icp import IcpConfig, _median_abs, icp_pair

W, H = 160, 120
_icp_jit = jax.jit(icp_pair, static_argnames="config")
# The hand, in world coordinates, on the desk beside the panel it pushes.
_HAND_WORLD = np.array([0.05, 0.7, 0.85, 1.0])


def _panel(dx: float) -> tuple[np.ndarray, np.ndarray]:
    """A panel standing on the desk, its large faces looking along x."""
    return np.array([-0.05 + dx, 0.45, 0.75]), np.array([0.0 + dx, 0.75, 1.05])


def _pair(slide_m: float, config: IcpConfig) -> tuple[float, int]:
    """A static camera on a desk and a wall (which leave x free) and a panel that the hand slides
    along x by slide_m between the frames: the translation error and the inlier count."""
    cam = base_camera_pose()
    k = default_intrinsics(W, H)
    planes, boxes = DESK_AND_WALL
    d0, _ = render_depth(
        cam,
        W,
        H,
        k,
        noise=Noise(),
        rng=np.random.default_rng(1),
        planes=planes,
        boxes=(*boxes, _panel(0.0)),
    )
    d1, _ = render_depth(
        cam,
        W,
        H,
        k,
        noise=Noise(),
        rng=np.random.default_rng(2),
        planes=planes,
        boxes=(*boxes, _panel(slide_m)),
    )
    hand = jnp.asarray((np.linalg.inv(cam) @ _HAND_WORLD)[:3], jnp.float32)
    none = jnp.zeros((H, W), bool)
    t_rel, st = _icp_jit(
        jnp.asarray(d1),
        jnp.asarray(d0),
        jnp.asarray(k, jnp.float32),
        jnp.eye(4),
        none,
        none,
        hand,
        hand,
        config=config,
    )
    assert not bool(st.failed)
    te, _ = pose_errors(np.asarray(t_rel, np.float64)[None], np.eye(4)[None])
    return float(te[0]), int(st.num_inliers)


NEAR = IcpConfig(loss="tukey", near_hand_radius_m=0.35)


def test_median_abs_matches_numpy() -> None:
    rng = np.random.default_rng(0)
    v = np.abs(rng.normal(scale=0.01, size=500)).astype(np.float32)
    mask = rng.random(500) < 0.6
    hi = 0.05
    v = np.minimum(v, hi)
    got = float(_median_abs(jnp.asarray(v), jnp.asarray(mask), hi))
    want = float(np.sort(v[mask])[int(np.ceil(0.5 * mask.sum())) - 1])
    assert abs(got - want) <= hi * 2.0**-10 + 1e-7, (got, want)


def test_a_moved_panel_drags_huber_but_not_the_near_hand_check() -> None:
    te_huber, _ = _pair(0.03, IcpConfig())
    te_near, _ = _pair(0.03, NEAR)
    assert te_huber > 0.015, te_huber  # the panel is the only x constraint: Huber follows it
    assert te_near < 0.005 and te_near < te_huber / 5, (te_near, te_huber)


def test_static_near_hand_points_are_kept() -> None:
    # Nothing moves: the check lets the near-hand points back in, so they still count.
    te_use, n_use = _pair(0.0, IcpConfig(loss="tukey"))
    te_near, n_near = _pair(0.0, NEAR)
    _, n_out = _pair(0.0, IcpConfig(loss="tukey", near_hand_radius_m=0.35, near_hand_verify=False))
    assert te_near < 0.005 and abs(te_near - te_use) < 0.002, (te_near, te_use)
    assert n_near > 0.95 * n_use and n_out < 0.9 * n_use, (n_near, n_use, n_out)


def test_jit_matches_eager_with_the_near_hand_check() -> None:
    rng = np.random.default_rng(3)
    cam = base_camera_pose()
    k = default_intrinsics(W, H)
    d0, _ = render_depth(cam, W, H, k, noise=Noise(), rng=rng)
    d1, _ = render_depth(cam, W, H, k, noise=Noise(), rng=rng)
    hand = jnp.asarray((np.linalg.inv(cam) @ _HAND_WORLD)[:3], jnp.float32)
    cfg = IcpConfig(levels=((8, 1, 0.1),), loss="tukey", near_hand_radius_m=0.35)
    none = jnp.zeros((H, W), bool)
    args = (jnp.asarray(d1), jnp.asarray(d0), jnp.asarray(k, jnp.float32), jnp.eye(4), none, none)
    t_jit, st_jit = jax.jit(icp_pair, static_argnames="config")(*args, hand, hand, config=cfg)
    with jax.disable_jit():
        t_eager, st_eager = icp_pair(*args, hand, hand, config=cfg)
    np.testing.assert_allclose(np.asarray(t_jit), np.asarray(t_eager), atol=1e-5)
    assert int(st_jit.num_inliers) == int(st_eager.num_inliers)


def test_config_rejects_a_bad_loss() -> None:
    with pytest.raises(ValueError, match=r"IcpConfig\.loss"):
        IcpConfig(loss="cauchy")
    with pytest.raises(ValueError, match="near_hand_radius_m"):
        IcpConfig(near_hand_radius_m=-1.0)
