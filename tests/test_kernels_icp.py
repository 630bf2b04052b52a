"""Point-to-plane ICP: known motions on analytic depth renders, hand exclusion, failure status,
jit against eager, vmap against a loop, no retrace, and the normals it rests on."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _depth_scenes import (
    Noise,
    default_intrinsics,
    pose_errors,
    render_depth,
    render_sequence,
)
from egoloc_jax.kernels.icp import IcpConfig, icp_batch, icp_pair, prepare_frame, register
from egoloc_jax.kernels.normals import backproject_grid, grid_normals

W, H = 160, 120
_icp_jit = jax.jit(icp_pair, static_argnames="config")


def _icp(src, tgt, k, init=None, ex_src=None, ex_tgt=None, config=IcpConfig()):
    """Always the same argument structure, so the tests share one compile."""
    dt = jnp.asarray(src).dtype
    init = jnp.eye(4, dtype=dt) if init is None else init
    ex_src = jnp.zeros(jnp.shape(src), bool) if ex_src is None else ex_src
    ex_tgt = jnp.zeros(jnp.shape(src), bool) if ex_tgt is None else ex_tgt
    return _icp_jit(src, tgt, jnp.asarray(k, dt), init, ex_src, ex_tgt, config=config)


_batch = jax.jit(icp_batch, static_argnames="config")


def _true_rel(poses: np.ndarray, src: int, tgt: int) -> np.ndarray:
    return np.linalg.inv(poses[tgt]) @ poses[src]


@pytest.fixture(scope="module")
def clean() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return render_sequence(6, W, H, fps=30, seed=0)


@pytest.fixture(scope="module")
def noisy() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return render_sequence(6, W, H, fps=30, seed=0, noise=Noise())


def test_grid_normals_of_a_plane() -> None:
    # A tilted plane z = 1 + 0.3 x: every interior normal is the plane's, facing the camera.
    k = jnp.asarray(default_intrinsics(W, H), jnp.float32)
    fx, _, cx, _ = default_intrinsics(W, H)
    u = np.arange(W)[None, :].repeat(H, 0)
    xr = (u - cx) / fx  # x = xr z, z = 1 + 0.3 xr z  =>  z = 1 / (1 - 0.3 xr)
    depth = jnp.asarray(1.0 / (1.0 - 0.3 * xr), jnp.float32)
    pts, valid = backproject_grid(depth, k, stride=4)
    n, ok = grid_normals(pts, valid)
    want = np.array([0.3, 0.0, -1.0]) / np.linalg.norm([0.3, 0.0, -1.0])
    got = np.asarray(n)[:, np.asarray(ok)].T
    assert np.asarray(ok)[1:-1, 1:-1].all() and not np.asarray(ok)[0].any()
    np.testing.assert_allclose(got, np.broadcast_to(want, got.shape), atol=1e-4)


def test_recovers_known_motion_noiseless(clean) -> None:
    depth, poses, k = clean
    for src, tgt in ((1, 0), (5, 0)):  # one frame apart, and five (about 4 cm)
        t_rel, st = _icp(jnp.asarray(depth[src]), jnp.asarray(depth[tgt]), jnp.asarray(k))
        te, re = pose_errors(np.asarray(t_rel)[None], _true_rel(poses, src, tgt)[None])
        assert te[0] < 5e-4 and re[0] < 0.05, (src, te, re)
        assert bool(st.valid) and not bool(st.failed) and bool(st.converged)
        assert float(st.inlier_ratio) > 0.7 and float(st.rms) < 2e-3


def test_recovers_known_motion_noisy(noisy) -> None:
    depth, poses, k = noisy
    for src, tgt in ((1, 0), (3, 2), (5, 0)):
        t_rel, st = _icp(jnp.asarray(depth[src]), jnp.asarray(depth[tgt]), jnp.asarray(k))
        te, re = pose_errors(np.asarray(t_rel)[None], _true_rel(poses, src, tgt)[None])
        assert te[0] < 3e-3 and re[0] < 0.3, (src, te, re)
        assert not bool(st.failed)


def _hand_pair(exclude: bool) -> tuple[float, float]:
    """A static camera and a large 'hand' sphere moving 3 cm towards the camera and sideways."""
    from _depth_scenes import base_camera_pose

    cam = base_camera_pose()
    k = default_intrinsics(W, H)
    fwd, right = cam[:3, 2], cam[:3, 0]
    centre0 = cam[:3, 3] + 0.45 * fwd
    centre1 = centre0 - 0.02 * fwd + 0.02 * right
    d0, lab0 = render_depth(cam, W, H, k, spheres=((centre0, 0.15),), noise=Noise())
    d1, lab1 = render_depth(cam, W, H, k, spheres=((centre1, 0.15),), noise=Noise(), rng=None)
    assert 0.25 < (lab1 == 1).mean() < 0.6  # the hand fills a large share of the view
    # Masks are always passed (all False when not excluding), so both calls share one compile.
    ex0 = jnp.asarray((lab0 == 1) & exclude)
    ex1 = jnp.asarray((lab1 == 1) & exclude)
    t_rel, st = _icp(jnp.asarray(d1), jnp.asarray(d0), jnp.asarray(k), None, ex1, ex0)
    assert not bool(st.failed)
    te, re = pose_errors(np.asarray(t_rel)[None], np.eye(4)[None])
    return float(te[0]), float(re[0])


def test_hand_exclusion_keeps_the_hand_from_driving_the_camera() -> None:
    te_ex, re_ex = _hand_pair(exclude=True)
    te_in, _ = _hand_pair(exclude=False)
    assert te_ex < 1.5e-3 and re_ex < 0.2, (te_ex, re_ex)
    assert te_in > 3 * te_ex and te_in > 2e-3, (te_in, te_ex)


def test_failed_pair_is_flagged_not_raised(noisy) -> None:
    depth, _, k = noisy
    empty = jnp.zeros_like(jnp.asarray(depth[0]))
    init = jnp.asarray(np.diag([1.0, 1.0, 1.0, 1.0]), jnp.float32).at[0, 3].set(0.01)
    t_rel, st = _icp(empty, jnp.asarray(depth[0]), jnp.asarray(k), init)
    assert bool(st.failed) and not bool(st.converged) and int(st.num_inliers) == 0
    np.testing.assert_allclose(np.asarray(t_rel), np.asarray(init))  # the guess is kept
    t_rel, st = _icp(jnp.asarray(depth[1]), empty, jnp.asarray(k))
    assert bool(st.failed) and np.all(np.isfinite(np.asarray(t_rel)))


def test_jit_matches_eager(noisy) -> None:
    depth, _, k = noisy
    cfg = IcpConfig(levels=((8, 1, 0.1),))  # eager dispatch is slow: keep it to one small level
    args = (jnp.asarray(depth[2]), jnp.asarray(depth[1]), jnp.asarray(k))
    t_jit, st_jit = _icp(*args, config=cfg)
    t_eager, st_eager = icp_pair(*args, config=cfg)
    np.testing.assert_allclose(np.asarray(t_jit), np.asarray(t_eager), atol=2e-5)
    assert int(st_jit.num_inliers) == int(st_eager.num_inliers)


def test_target_read_in_a_stack_matches_the_lone_frame(noisy) -> None:
    # The egomotion scan reads its keyframe inside the stack of every frame's maps
    # (target_index) instead of copying it out: the answer must be the same, bit for bit.
    depth, _, k = noisy
    cfg = IcpConfig(levels=((8, 2, 0.1), (4, 2, 0.03)), near_hand_radius_m=0.3, loss="tukey")
    kk = jnp.asarray(k, jnp.float32)
    hands = jnp.tile(jnp.asarray([0.0, 0.1, 0.8], jnp.float32), (depth.shape[0], 1))
    stack = jax.vmap(lambda d, c: prepare_frame(d, kk, None, c, config=cfg))(
        jnp.asarray(depth, jnp.float32), hands
    )
    frame = lambda i: jax.tree.map(lambda a: a[i], stack)  # noqa: E731
    lone = jax.jit(lambda s, t: register(s, t, kk, config=cfg))
    stacked = jax.jit(lambda s, i: register(s, stack, kk, config=cfg, target_index=i))
    for src, tgt in ((1, 0), (4, 2), (5, 5)):
        t_lone, st_lone = lone(frame(src), frame(tgt))
        t_stack, st_stack = stacked(frame(src), jnp.int32(tgt))
        np.testing.assert_array_equal(np.asarray(t_stack), np.asarray(t_lone))
        assert int(st_stack.num_inliers) == int(st_lone.num_inliers) > 0
        np.testing.assert_array_equal(np.asarray(st_stack.rms), np.asarray(st_lone.rms))


def test_batch_matches_loop_masks_padding_and_does_not_retrace(noisy) -> None:
    depth, _, k = noisy
    traces = []

    def counted(*a, config):
        traces.append(1)
        return icp_batch(*a, config=config)

    batched = jax.jit(counted, static_argnames="config")
    src, tgt = jnp.asarray(depth[1:5]), jnp.asarray(depth[0:4])
    kk = jnp.broadcast_to(jnp.asarray(k, jnp.float32), (4, 4))
    mask = jnp.asarray([True, True, True, False])
    t_b, st_b = batched(src, tgt, kk, mask, config=IcpConfig())
    for i in range(3):
        t_i, st_i = _icp(src[i], tgt[i], kk[i])
        np.testing.assert_allclose(np.asarray(t_b[i]), np.asarray(t_i), atol=2e-5)
        assert int(st_b.num_inliers[i]) == int(st_i.num_inliers)
    np.testing.assert_array_equal(np.asarray(t_b[3]), np.eye(4))
    assert not bool(st_b.valid[3]) and not bool(st_b.failed[3])
    batched(src[::-1], tgt[::-1], kk, mask, config=IcpConfig())  # same shapes, new values
    assert len(traces) == 1


def test_dtype_follows_input(clean) -> None:
    depth, poses, k = clean
    with jax.enable_x64(True):
        t_rel, st = _icp(jnp.asarray(depth[1], jnp.float64), jnp.asarray(depth[0], jnp.float64), k)
        assert t_rel.dtype == jnp.float64 and st.rms.dtype == jnp.float64
        te, _ = pose_errors(np.asarray(t_rel)[None], _true_rel(poses, 1, 0)[None])
        assert te[0] < 5e-4


def test_bad_shapes_name_the_argument() -> None:
    d = jnp.zeros((H, W), jnp.float32)
    with pytest.raises(ValueError, match="target_depth"):
        icp_pair(d, d[:-1], jnp.zeros(4))
    with pytest.raises(ValueError, match="intrinsics"):
        icp_pair(d, d, jnp.zeros(3))
    with pytest.raises(ValueError, match="source_depth"):
        icp_batch(d, d, jnp.zeros((1, 4)))


def test_config_rejects_bad_levels() -> None:
    with pytest.raises(ValueError, match="levels"):
        IcpConfig(levels=())
    with pytest.raises(ValueError, match="levels"):
        IcpConfig(levels=((4, 0, 0.05),))
