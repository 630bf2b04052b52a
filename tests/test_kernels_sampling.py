"""Anchor candidates, unit-free softmax weights, uniform fallback and sampling with exclusion."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from egoloc_jax.kernels.sampling import (
    anchor_candidates,
    batched_anchor_candidates,
    nearest_frames,
    sample_anchor,
    softmax_weights,
    speed_scale,
)
from hypothesis import given, settings
from hypothesis import strategies as st

T = 32
_cands = jax.jit(partial(anchor_candidates, n_ac=5, spacing=4))
_sample = jax.jit(sample_anchor)
_weights = jax.jit(softmax_weights)


def _nearest_reference(t: float, length: int, n: int) -> list[int]:
    frames = sorted(range(length), key=lambda f: (abs(f - t), f))[:n]
    return sorted(frames)


def test_nearest_frames_are_the_closest_distinct_ones() -> None:
    f = jax.jit(partial(nearest_frames, n_ac=5))
    for t in [0.0, 0.4, 3.2, 10.5, 10.51, 29.9, 31.0]:
        frames, mask = f(jnp.float32(t), 32)
        got = np.asarray(frames)[np.asarray(mask)].tolist()
        ref = _nearest_reference(t, 32, 5)
        # Ties (t exactly half-way) may break either way; distances must match.
        assert sorted(abs(g - t) for g in got) == sorted(abs(r - t) for r in ref)
        assert len(set(got)) == 5
    frames, mask = f(jnp.float32(1.0), 3)  # clip shorter than N_ac
    assert np.asarray(frames)[np.asarray(mask)].tolist() == [0, 1, 2]


def test_candidates_and_weights() -> None:
    speed = jnp.asarray(np.abs(np.arange(T) - 12.3) * 0.1 + 0.05, jnp.float32)
    minima_t = jnp.asarray([12.3, 30.9, 0.0, 0.0], jnp.float32)
    minima_mask = jnp.asarray([True, True, False, False])
    c = _cands(minima_t, minima_mask, speed, T)
    assert not bool(c.used_uniform)
    assert np.asarray(c.frames[0]).tolist() == [10, 11, 12, 13, 14]
    assert np.asarray(c.frames[1]).tolist() == [27, 28, 29, 30, 31]  # shifted inside the clip
    w = np.asarray(c.weights)
    np.testing.assert_allclose(w[:2].sum(axis=1), 1.0, atol=1e-6)
    assert np.all(w[2:] == 0) and not np.any(np.asarray(c.mask)[2:])
    assert np.argmax(w[0]) == 2  # frame 12 is the slowest
    v0 = np.asarray(speed)[np.asarray(c.frames[0])]
    order = np.argsort(v0)
    assert np.all(np.diff(w[0][order]) <= 1e-7)  # weights fall as speed rises


def test_weights_are_unit_free() -> None:
    rng = np.random.default_rng(0)
    speed = rng.uniform(0.0, 1.0, size=T).astype(np.float32)
    minima_t = jnp.asarray([5.0, 20.0, 0.0, 0.0], jnp.float32)
    minima_mask = jnp.asarray([True, True, False, False])
    a = _cands(minima_t, minima_mask, jnp.asarray(speed), T)
    b = _cands(minima_t, minima_mask, jnp.asarray(1000.0 * speed), T)  # m/s -> mm/s
    np.testing.assert_allclose(np.asarray(a.weights), np.asarray(b.weights), rtol=1e-5)


def test_uniform_when_no_minimum() -> None:
    speed = jnp.linspace(1.0, 0.0, T)
    c = _cands(jnp.zeros(4), jnp.zeros(4, bool), speed, 30)
    assert bool(c.used_uniform)
    frames = np.asarray(c.frames)[np.asarray(c.mask)]
    np.testing.assert_array_equal(frames, np.arange(2, 30, 4))  # spacing N_adj^2 = 4
    w = np.asarray(c.weights)
    rows = np.asarray(c.row_mask)
    np.testing.assert_allclose(w[rows].sum(axis=1), 1.0, atol=1e-6)


def test_speed_scale_falls_back_when_still() -> None:
    assert float(speed_scale(jnp.zeros(T), T)) == 1.0
    v = jnp.zeros(T).at[3].set(4.0)
    assert float(speed_scale(v, T)) == 4.0 / T  # median 0, mean used


def test_sampling_never_returns_an_excluded_candidate() -> None:
    w = jnp.asarray([0.1, 0.4, 0.2, 0.3, 0.0])
    available = jnp.asarray([True, True, True, True, True])
    key = jax.random.key(0)
    drawn = []
    for _ in range(5):
        key, sub = jax.random.split(key)
        idx, available = _sample(sub, w, available)
        drawn.append(int(idx))
    assert sorted(drawn[:4]) == [0, 1, 2, 3]  # each positive-weight candidate once
    assert drawn[4] == -1  # empty pool; the zero-weight candidate is never drawn
    assert not bool(jnp.any(available[:4]))


def test_sampling_follows_the_weights() -> None:
    w = jnp.asarray([0.7, 0.2, 0.1])
    keys = jax.random.split(jax.random.key(1), 4000)
    idx, _ = jax.jit(jax.vmap(sample_anchor, in_axes=(0, None, None)))(keys, w, jnp.ones(3, bool))
    freq = np.bincount(np.asarray(idx), minlength=3) / 4000
    np.testing.assert_allclose(freq, [0.7, 0.2, 0.1], atol=0.03)


def test_vmap_matches_loop_jit_matches_eager_no_retrace() -> None:
    traces = []

    def run(mt, mm, v, n):
        traces.append(1)
        return batched_anchor_candidates(mt, mm, v, n, n_ac=5, spacing=4)

    f = jax.jit(run)
    rng = np.random.default_rng(2)
    for _ in range(2):
        mt = jnp.asarray(rng.uniform(0, T - 1, size=(3, 4)).astype(np.float32))
        mm = jnp.asarray(rng.uniform(size=(3, 4)) < 0.6)
        v = jnp.asarray(rng.uniform(size=(3, T)).astype(np.float32))
        n = jnp.asarray(rng.integers(3, T + 1, size=3))
        out = f(mt, mm, v, n)
        for i in range(3):
            one = _cands(mt[i], mm[i], v[i], n[i])
            np.testing.assert_array_equal(np.asarray(out.frames[i]), np.asarray(one.frames))
            np.testing.assert_allclose(np.asarray(out.weights[i]), np.asarray(one.weights))
    assert len(traces) == 1
    eager = anchor_candidates(mt[0], mm[0], v[0], n[0], n_ac=5, spacing=4)
    np.testing.assert_allclose(np.asarray(eager.weights), np.asarray(out.weights[0]), atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    v=st.lists(st.floats(0.0, 50.0), min_size=5, max_size=5),
    mask=st.lists(st.booleans(), min_size=5, max_size=5),
    scale=st.floats(0.01, 100.0),
)
def test_weights_sum_to_one_and_fall_with_speed(v, mask, scale) -> None:
    v = np.asarray(v, np.float32)
    m = np.asarray(mask)
    w = np.asarray(_weights(jnp.asarray(v), jnp.asarray(m), jnp.float32(scale)))
    assert np.all(w[~m] == 0)
    if m.any():
        assert abs(w.sum() - 1.0) < 1e-5
        vm, wm = v[m], w[m]
        order = np.argsort(vm, kind="stable")
        assert np.all(np.diff(wm[order]) <= 1e-7)
    else:
        assert w.sum() == 0
