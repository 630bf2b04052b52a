"""Egomotion of a clip: drift against Open3D on the same noisy frames, padding, failure status,
batch against single clips, and no retrace for a second bucket of the same shape."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _depth_scenes import DESK_AND_WALL, Noise, pose_errors, render_sequence
from egoloc_jax.kernels.egomotion import EgomotionConfig, egomotion_batch, egomotion_clip
from egoloc_jax.kernels.icp import IcpConfig

W, H, T = 160, 120, 40
_clip = jax.jit(egomotion_clip, static_argnames="config")


@pytest.fixture(scope="module")
def seq() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return render_sequence(T, W, H, fps=30, seed=3, noise=Noise())


def _run(depth: np.ndarray, k: np.ndarray, length: int | None = None, config=EgomotionConfig()):
    n = depth.shape[0] if length is None else length
    return _clip(
        jnp.asarray(depth),
        jnp.asarray(k, jnp.float32),
        jnp.asarray(n, jnp.int32),
        jnp.zeros(depth.shape, bool),
        config=config,
    )


def test_motion_prior_stops_sliding_along_a_desk_and_a_wall() -> None:
    # Desk and wall meet along x: point-to-plane ICP sees almost nothing of x and, without the
    # prior, slides there by metres over 40 frames at 5 fps; the weak prior holds it.
    depth, poses, k = render_sequence(
        T, W, H, fps=5, seed=3, noise=Noise(), scale=0.3, scene=DESK_AND_WALL
    )
    te, _ = pose_errors(np.asarray(_run(depth, k).poses, np.float64), poses)
    free = EgomotionConfig(icp=IcpConfig(prior_trans=0.0))
    te_free, _ = pose_errors(np.asarray(_run(depth, k, config=free).poses, np.float64), poses)
    assert te[-1] < 0.03 and te.max() < 0.1, te
    assert te_free[-1] > 10 * te[-1], (te_free[-1], te[-1])


def test_drift_is_no_worse_than_open3d(seq) -> None:
    from _open3d_ref import LegacyIcp, TensorOdometry, chain

    depth, poses, k = seq
    res = _run(depth, k)
    te, re = pose_errors(np.asarray(res.poses, np.float64), poses)
    assert bool(res.status.ok) and int(res.status.num_failed) == 0
    odo = TensorOdometry(k)
    rel_odo = [odo.pair(depth[i], depth[i - 1]) for i in range(1, T)]
    te_o, re_o = pose_errors(chain(np.stack(rel_odo)), poses)
    # The legacy cloud API on every 2nd pixel: at 160x120, every 4th leaves too few neighbours for
    # its KD-tree normals.
    leg = LegacyIcp(k, stride=2)
    rel_leg = [leg.pair(depth[i], depth[i - 1]) for i in range(1, T)]
    te_l, re_l = pose_errors(chain(np.stack(rel_leg)), poses)
    best_t = min(te_o[-1], te_l[-1])
    best_r = min(re_o[-1], re_l[-1])
    msg = f"ours {te[-1]:.4f} m {re[-1]:.3f} deg; odometry {te_o[-1]:.4f} {re_o[-1]:.3f}; legacy {te_l[-1]:.4f} {re_l[-1]:.3f}"
    assert te[-1] <= 1.1 * best_t + 5e-4, msg
    assert re[-1] <= 1.1 * best_r + 0.05, msg
    assert te.max() < 0.01, msg


def test_poses_convention_and_padding(seq) -> None:
    depth, poses, k = seq
    n = 25
    res = _run(depth, k, length=n)
    p = np.asarray(res.poses)
    np.testing.assert_array_equal(p[0], np.eye(4))
    np.testing.assert_allclose(p[n:], np.broadcast_to(p[n - 1], p[n:].shape))  # held pose
    st = res.pair_status
    assert not bool(st.valid[0]) and bool(st.valid[1:n].all()) and not bool(st.valid[n:].any())
    assert int(res.status.num_pairs) == n - 1
    kf = np.asarray(res.keyframe)
    assert kf[0] == -1 and (kf[n:] == -1).all() and (kf[1:n] < np.arange(1, n)).all()
    assert 1 < int(res.status.num_keyframes) <= n // EgomotionConfig().keyframe_every + 2
    te, _ = pose_errors(p[:n].astype(np.float64), poses[:n])
    assert te.max() < 0.01


def test_empty_frames_are_counted_and_survived(seq) -> None:
    depth, poses, k = seq
    broken = depth.copy()
    broken[10:13] = 0.0  # the sensor drops three frames
    res = _run(broken, k)
    st = res.pair_status
    assert bool(st.failed[10:13].all()) and int(res.status.num_failed) == 3
    assert bool(res.status.ok)  # 3 of 39 pairs is under the failure ratio
    assert np.all(np.isfinite(np.asarray(res.poses)))
    # Frames after the gap are registered again, against a keyframe before it.
    assert not bool(st.failed[13:].any())
    te, _ = pose_errors(np.asarray(res.poses, np.float64), poses)
    assert te[13:].max() < 0.02, te  # the gap costs at most the motion it spans
    all_broken = _run(np.zeros_like(depth), k)
    assert not bool(all_broken.status.ok) and int(all_broken.status.num_failed) == T - 1


def test_batch_matches_single_clips_and_does_not_retrace(seq) -> None:
    depth, _, k = seq
    traces = []

    def counted(*a, config):
        traces.append(1)
        return egomotion_batch(*a, config=config)

    # Full-length clips and the default config, so the single-clip runs reuse _clip's compile.
    cfg = EgomotionConfig()
    batched = jax.jit(counted, static_argnames="config")
    d = jnp.asarray(np.stack([depth, depth[::-1]]))
    kk = jnp.broadcast_to(jnp.asarray(k, jnp.float32), (2, 4))
    lengths = jnp.asarray([T, 29], jnp.int32)
    ex = jnp.zeros(d.shape, bool)
    res = batched(d, kk, lengths, ex, config=cfg)
    for b in range(2):
        one = _clip(d[b], kk[b], lengths[b], ex[b], config=cfg)
        diff = np.abs(np.asarray(res.poses[b]) - np.asarray(one.poses)).max()
        # float32 reduction order differs under vmap, and robust weights amplify it a little
        # along the chain: sub-millimetre agreement is the honest bound.
        assert diff < 1e-3, diff
        assert int(res.status.num_pairs[b]) == int(lengths[b]) - 1
    batched(d[::-1], kk, lengths[::-1], ex, config=cfg)
    assert len(traces) == 1


def test_hand_points_leave_a_static_clip_as_it_was(seq) -> None:
    # The near-hand check only re-admits points the rest of the scene explains: on a static
    # scene, a hand point in the middle of the view must not cost accuracy (and empty hand_valid
    # frames must change nothing).
    depth, poses, k = seq
    n = depth.shape[0]
    centre = np.array([0.0, 0.1, 0.9], np.float32)
    hand = jnp.asarray(np.broadcast_to(centre, (n, 3)).copy())
    valid = jnp.asarray(np.arange(n) % 2 == 0)
    args = (jnp.asarray(depth), jnp.asarray(k, jnp.float32), jnp.asarray(n, jnp.int32))
    ex = jnp.zeros(depth.shape, bool)
    with_hand = _clip(*args, ex, hand, valid, config=EgomotionConfig())
    te_hand, _ = pose_errors(np.asarray(with_hand.poses, np.float64), poses)
    te_none, _ = pose_errors(np.asarray(_run(depth, k).poses, np.float64), poses)
    assert te_hand[-1] < 0.02 and te_hand.max() < max(2 * te_none.max(), 0.02), (te_hand, te_none)
