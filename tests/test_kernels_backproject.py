"""Wrist back-projection (robust depth, OpenCV pinhole) and the global trajectory (jumps, gaps)."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from egoloc_jax.kernels.backproject import (
    backproject,
    backproject_clips,
    backproject_frames,
    project,
    wrist_point,
)
from egoloc_jax.kernels.trajectory import fill_gaps, global_trajectory, reject_jumps
from hypothesis import given, settings
from hypothesis import strategies as st

H, W = 48, 64
K = np.asarray([60.0, 62.0, 31.5, 23.5], np.float32)  # fx, fy, cx, cy
_point = jax.jit(partial(wrist_point, window=9, depth_scale=0.001))
_roundtrip = jax.jit(lambda uv, z, k: project(backproject(uv, z, k), k))


def _robust_reference(depth_mm: np.ndarray, u: float, v: float) -> tuple[float, bool]:
    """NumPy version of the nearest-cluster statistic (quantile 0.25, band 4 cm)."""
    u0, v0 = round(u), round(v)
    vals = []
    for r in range(v0 - 4, v0 + 5):
        for c in range(u0 - 4, u0 + 5):
            if 0 <= r < H and 0 <= c < W:
                z = depth_mm[r, c] * 0.001
                if 0.1 <= z <= 10.0:
                    vals.append(z)
    if not (0 <= u0 < W and 0 <= v0 < H) or len(vals) < 3:
        return 0.0, False
    zs = np.sort(vals)
    zq = zs[int(np.floor(0.25 * (len(zs) - 1)))]
    band = zs[np.abs(zs - zq) <= 0.04]
    return float(np.median(band)), True


def _scene(rng: np.random.Generator) -> np.ndarray:
    """A hand blob at about 0.45 m on a 1.3 m background, with holes and noise (uint16 mm)."""
    depth = np.full((H, W), 1300.0) + rng.normal(0, 3, (H, W))
    yy, xx = np.mgrid[0:H, 0:W]
    hand = (xx - 30) ** 2 / 80 + (yy - 22) ** 2 / 40 < 1
    depth[hand] = 450 + rng.normal(0, 2, hand.sum())
    depth[rng.uniform(size=(H, W)) < 0.15] = 0
    return np.clip(depth, 0, 65535).astype(np.uint16)


def test_robust_depth_matches_numpy_and_ignores_background() -> None:
    rng = np.random.default_rng(0)
    depth = _scene(rng)
    for u, v in [(30.2, 22.4), (36.6, 23.0), (22.0, 20.0), (1.0, 1.0), (63.4, 47.2), (-3.0, 5.0)]:
        s = _point(jnp.asarray(depth), jnp.asarray([u, v], jnp.float32), True, K)
        z_ref, ok_ref = _robust_reference(depth, u, v)
        assert bool(s.valid) == ok_ref
        if ok_ref:
            np.testing.assert_allclose(float(s.depth), z_ref, atol=1e-6)
            fx, fy, cx, cy = K
            xyz_ref = [(u - cx) * z_ref / fx, (v - cy) * z_ref / fy, z_ref]
            np.testing.assert_allclose(np.asarray(s.xyz), xyz_ref, atol=1e-6)
    # On the hand's edge the window sees both surfaces; the hand wins.
    s = _point(jnp.asarray(depth), jnp.asarray([36.6, 23.0], jnp.float32), True, K)
    assert abs(float(s.depth) - 0.45) < 0.01


def test_holes_and_missing_keypoints_are_invalid() -> None:
    depth = np.zeros((H, W), np.uint16)
    depth[20, 30] = 500  # one reading in the window: below min_valid
    s = _point(jnp.asarray(depth), jnp.asarray([30.0, 20.0], jnp.float32), True, K)
    assert not bool(s.valid) and np.all(np.asarray(s.xyz) == 0)
    depth[:] = 500
    s = _point(jnp.asarray(depth), jnp.asarray([30.0, 20.0], jnp.float32), False, K)
    assert not bool(s.valid)
    s = _point(jnp.asarray(depth), jnp.asarray([np.nan, 20.0], jnp.float32), True, K)
    assert not bool(s.valid)


def test_batched_matches_loop_and_eager() -> None:
    rng = np.random.default_rng(1)
    depth = np.stack([_scene(rng) for _ in range(4)]).reshape(2, 2, H, W)
    uv = rng.uniform([5, 5], [W - 5, H - 5], size=(2, 2, 2)).astype(np.float32)
    ok = np.asarray([[True, False], [True, True]])
    kk = np.stack([K, K * np.asarray([1.1, 1.1, 1.0, 1.0], np.float32)])
    f = jax.jit(partial(backproject_clips, window=9, depth_scale=0.001))
    out = f(jnp.asarray(depth), jnp.asarray(uv), jnp.asarray(ok), jnp.asarray(kk))
    for b in range(2):
        for t in range(2):
            one = _point(jnp.asarray(depth[b, t]), jnp.asarray(uv[b, t]), ok[b, t], kk[b])
            np.testing.assert_allclose(np.asarray(out.xyz[b, t]), np.asarray(one.xyz))
            assert bool(out.valid[b, t]) == bool(one.valid)
    eager = backproject_frames(
        jnp.asarray(depth[1]),
        jnp.asarray(uv[1]),
        jnp.asarray(ok[1]),
        jnp.asarray(kk[1]),
        window=9,
        depth_scale=0.001,
    )
    np.testing.assert_allclose(np.asarray(eager.xyz), np.asarray(out.xyz[1]), atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    u=st.floats(-50, 700),
    v=st.floats(-50, 500),
    z=st.floats(0.2, 8.0),
    fx=st.floats(200, 900),
    fy=st.floats(200, 900),
    cx=st.floats(300, 340),
    cy=st.floats(220, 260),
)
def test_backproject_then_project_gives_the_pixel_back(u, v, z, fx, fy, cx, cy) -> None:
    k = jnp.asarray([fx, fy, cx, cy], jnp.float32)
    got = np.asarray(_roundtrip(jnp.asarray([u, v], jnp.float32), jnp.float32(z), k))
    np.testing.assert_allclose(got, [u, v], atol=2e-3)


# The trajectory -----------------------------------------------------------------------------

_traj = jax.jit(partial(global_trajectory, fps=30.0))


def _poses(n: int, rng: np.random.Generator) -> np.ndarray:
    out = np.tile(np.eye(4), (n, 1, 1))
    for t in range(1, n):
        a = 0.01 * t
        out[t, :3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
        out[t, :3, 3] = [0.002 * t, 0.0, -0.001 * t]
    return out


def test_global_trajectory_rejects_spikes_and_fills_gaps() -> None:
    rng = np.random.default_rng(2)
    n, length = 40, 36
    t = np.arange(n) / 30.0
    g_true = np.stack([0.1 * np.sin(t * 3), 0.05 * t, 0.5 + 0.02 * t], axis=1)
    poses = _poses(n, rng)
    # camera points: invert each pose
    cam = np.einsum("tji,tj->ti", poses[:, :3, :3], g_true - poses[:, :3, 3])
    valid = np.ones(n, bool)
    valid[[5, 6, 7, 20]] = False  # detector gaps
    cam_bad = cam.copy()
    cam_bad[12] *= 2.5  # depth read on the background: along the ray, far behind
    cam_bad[25:27] *= 2.0  # two adjacent spikes
    out = _traj(
        jnp.asarray(cam_bad, jnp.float32),
        jnp.asarray(valid),
        length,
        jnp.asarray(poses, jnp.float32),
    )
    v = np.asarray(out.valid)
    assert not v[12] and not v[25] and not v[26]
    assert v[[0, 4, 8, 11, 13, 24, 27, 35]].all()
    assert not v[length:].any()
    interp = np.asarray(out.interpolated)
    assert interp[[5, 6, 7, 12, 20, 25, 26]].all() and interp.sum() == 7
    pts = np.asarray(out.points)
    np.testing.assert_allclose(pts[:length], g_true[:length], atol=2e-3)  # smooth: lerp is close
    assert np.all(pts[length:] == 0)


def test_fill_gaps_holds_the_ends_and_is_exact_linear() -> None:
    x = jnp.asarray(np.arange(10, dtype=np.float32)[:, None] * [1.0, -2.0])
    valid = jnp.asarray([False, False, True, True, False, False, True, True, False, False])
    out = jax.jit(fill_gaps)(x, valid, 9)
    p = np.asarray(out.points)
    np.testing.assert_allclose(p[:2], [[2, -4], [2, -4]])  # held
    np.testing.assert_allclose(p[4:6], [[4, -8], [5, -10]])  # linear between 3 and 6
    np.testing.assert_allclose(p[8], [7, -14])  # held at the end of the valid length
    assert np.all(p[9] == 0)
    none = jax.jit(fill_gaps)(x, jnp.zeros(10, bool), 9)
    assert not bool(none.has_data) and not np.asarray(none.interpolated).any()


def test_reject_jumps_keeps_fast_but_plausible_motion() -> None:
    t = np.arange(30) / 30.0
    x = np.stack([1.5 * t, 0 * t, 0.5 + 0 * t], axis=1)  # 1.5 m/s: fast, plausible
    keep = jax.jit(partial(reject_jumps, fps=30.0))(
        jnp.asarray(x, jnp.float32), jnp.ones(30, bool), 30
    )
    assert bool(jnp.all(keep))
