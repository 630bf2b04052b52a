"""Speed and the chained per-clip dynamics on synthetic reach-grasp-carry-release motion."""

from __future__ import annotations

from functools import cache, partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from egoloc_jax.kernels.dynamics import (
    STATUS_NO_DATA,
    STATUS_SHORT,
    STATUS_UNIFORM,
    batched_dynamics,
    clip_dynamics,
    default_window,
)
from egoloc_jax.kernels.speed import batched_speed, speed

BUCKET = {5.0: 32, 30.0: 160}
B = 6  # one batch shape for every batched call: each new shape is a compile


def _minjerk(p0: np.ndarray, p1: np.ndarray, n: int) -> np.ndarray:
    tau = np.linspace(0.0, 1.0, n, endpoint=False)[:, None]
    return p0 + (p1 - p0) * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)


def reach_grasp_carry_release(fps: float, noise: float, seed: int) -> tuple[np.ndarray, list[int]]:
    """Rest, reach (contact at its end), carry (release at its end), retract, rest; metres."""
    a, b, c, d = (
        np.asarray(p) for p in ([0, 0, 0.5], [0.3, 0.1, 0.6], [0, 0.25, 0.55], [-0.1, 0, 0.4])
    )
    segments = [(a, a, 0.6), (a, b, 1.0), (b, c, 1.2), (c, d, 0.9), (d, d, 0.5)]
    parts, events, t = [], [], 0
    for i, (p, q, dur) in enumerate(segments):
        n = round(dur * fps)
        parts.append(_minjerk(p, q, n))
        t += n
        if i in (1, 2):
            events.append(t)  # the hand is still at this frame: zero speed
    x = np.concatenate(parts)
    x = x + np.random.default_rng(seed).normal(scale=noise, size=x.shape)
    return x, events


@cache
def _batched(fps: float):
    return jax.jit(partial(batched_dynamics, fps=fps, max_minima=8))


def _pad(x: np.ndarray, t_len: int) -> np.ndarray:
    out = np.zeros((t_len, x.shape[1]), np.float32)
    out[: len(x)] = x
    return out


def test_speed_matches_numpy_3d_and_2d() -> None:
    rng = np.random.default_rng(0)
    for dim in (3, 2):
        h = rng.normal(size=(12, dim)).astype(np.float32)
        v = np.asarray(jax.jit(partial(speed, fps=5.0))(jnp.asarray(h), 9))
        ref = np.linalg.norm(np.diff(h[:9], axis=0), axis=1) * 5.0
        np.testing.assert_allclose(v[:8], ref, rtol=1e-5)
        assert v[8] == v[7] and np.all(v[9:] == 0)
    hb = rng.normal(size=(2, 12, 3)).astype(np.float32)
    vb = jax.jit(partial(batched_speed, fps=5.0))(jnp.asarray(hb), jnp.asarray([12, 1]))
    eager = speed(jnp.asarray(hb[0]), 12, fps=5.0)
    np.testing.assert_allclose(np.asarray(vb[0]), np.asarray(eager), rtol=1e-6)
    assert np.all(np.asarray(vb[1]) == 0)  # one frame: no motion


def test_default_window_per_fps() -> None:
    assert default_window(5.0) == 5
    assert default_window(30.0) == 15
    assert default_window(60.0, polyorder=3) == 31
    assert default_window(2.0, polyorder=3) == 7


@pytest.mark.parametrize("fps", [5.0, 30.0])
def test_candidates_include_the_true_slow_frames(fps: float) -> None:
    t_len = BUCKET[fps]
    clips, events = [], []
    for seed, noise in enumerate([0.0, 0.0, 0.001, 0.001, 0.001, 0.001][:B]):
        x, ev = reach_grasp_carry_release(fps, noise, seed)
        clips.append(_pad(x, t_len))
        events.append(ev)
    length = len(x)
    out = _batched(fps)(
        jnp.asarray(np.stack(clips)),
        jnp.ones((len(clips), t_len), bool),
        jnp.full((len(clips),), length, jnp.int32),
    )
    cands = np.asarray(out.candidates)
    cmask = np.asarray(out.candidate_mask)
    for i, ev in enumerate(events):
        frames = cands[i][cmask[i]]
        # Exact at 5 fps; at 30 fps 1 mm of jitter may shift the minimum by a frame.
        tol = 0 if (fps == 5.0 or i < 2) else 1
        for e in ev:
            assert np.abs(frames - e).min() <= tol, (fps, i, e, frames)
        minima_rows = np.asarray(out.minima_mask[i])
        w = np.asarray(out.weights[i])[: len(minima_rows)][minima_rows]
        np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-5)
    assert not np.asarray(out.used_uniform).any()
    assert np.all(np.asarray(out.status) == 0)


def test_2d_mode_on_image_points() -> None:
    x, ev = reach_grasp_carry_release(5.0, 0.0, 0)
    uv = 600.0 * x[:, :2] / x[:, 2:3] + [320.0, 240.0]  # pixels: the SASS-2D input
    out = jax.jit(partial(clip_dynamics, fps=5.0, max_minima=8))(
        jnp.asarray(_pad(uv, 32)), jnp.ones(32, bool), len(uv)
    )
    frames = np.asarray(out.candidates)[np.asarray(out.candidate_mask)]
    for e in ev:
        assert np.abs(frames - e).min() <= 1


def test_statuses_and_uniform_fallback() -> None:
    t_len = BUCKET[5.0]
    line = np.zeros((t_len, 3), np.float32)
    line[:, 0] = np.arange(t_len) * 0.02  # constant speed: no minimum at all
    wrist = jnp.asarray(np.stack([line] * B))
    valid = jnp.ones((B, t_len), bool).at[1].set(False)
    out = _batched(5.0)(wrist, valid, jnp.asarray([30, 30, 3, 30, 30, 30], jnp.int32))
    status = np.asarray(out.status)
    assert status[0] == STATUS_UNIFORM and bool(out.used_uniform[0])
    frames = np.asarray(out.candidates[0])[np.asarray(out.candidate_mask[0])]
    np.testing.assert_array_equal(frames, np.arange(2, 30, 4))
    assert status[1] & STATUS_NO_DATA
    assert status[2] & STATUS_SHORT


def test_vmap_matches_loop_no_retrace_and_gaps_are_flagged() -> None:
    f = _batched(5.0)
    single = jax.jit(partial(clip_dynamics, fps=5.0, max_minima=8))
    rng = np.random.default_rng(5)
    sizes = []
    for trial in range(2):
        clips, lengths = [], []
        for s in range(B):
            x, _ = reach_grasp_carry_release(5.0, 0.002, 10 * trial + s)
            cut = int(rng.integers(12, len(x) + 1))
            clips.append(_pad(x[:cut], 32))
            lengths.append(cut)
        valid = np.ones((B, 32), bool)
        valid[0, 5:7] = False
        out = f(jnp.asarray(np.stack(clips)), jnp.asarray(valid), jnp.asarray(lengths, jnp.int32))
        sizes.append(f._cache_size())
        for i in range(0, B, 2):
            one = single(jnp.asarray(clips[i]), jnp.asarray(valid[i]), lengths[i])
            np.testing.assert_allclose(
                np.asarray(out.speed_smooth[i]), np.asarray(one.speed_smooth), atol=1e-5
            )
            np.testing.assert_array_equal(np.asarray(out.candidates[i]), np.asarray(one.candidates))
        assert np.asarray(out.interpolated[0]).tolist()[4:8] == [False, True, True, False]
    assert sizes[1] == sizes[0]  # the second batch in the bucket did not compile again
