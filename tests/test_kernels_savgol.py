"""Savitzky-Golay kernel: scipy agreement in every mode, edges by valid length, properties."""

from __future__ import annotations

from functools import cache, partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from egoloc_jax.kernels.savgol import (
    SAVGOL_MODES,
    batched_savgol_filter,
    effective_window,
    savgol_filter,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import savgol_filter as scipy_savgol

CASES = [(5, 2), (7, 3), (11, 2), (15, 4), (3, 0)]
LENGTHS = [1, 2, 3, 5, 6, 9, 14, 33, 40]


@cache
def _jitted(window: int, order: int, mode: str):
    return jax.jit(partial(savgol_filter, window=window, polyorder=order, mode=mode, cval=0.25))


def _reference(x: np.ndarray, length: int, window: int, order: int, mode: str) -> np.ndarray:
    w, p = effective_window(length, window, order)
    return scipy_savgol(x[:length], w, p, mode=mode, cval=0.25)


@pytest.mark.parametrize("mode", SAVGOL_MODES)
def test_matches_scipy_float64_every_length(mode: str) -> None:
    rng = np.random.default_rng(0)
    with jax.enable_x64(True):
        for window, order in CASES:
            f = _jitted(window, order, mode)
            for length in LENGTHS:
                x = rng.normal(size=40)
                y = np.asarray(f(jnp.asarray(x), length))
                assert y.dtype == np.float64
                ref = _reference(x, length, window, order, mode)
                np.testing.assert_allclose(y[:length], ref, rtol=0, atol=1e-10)
                assert np.all(y[length:] == 0)


@pytest.mark.parametrize("mode", SAVGOL_MODES)
def test_matches_scipy_float32(mode: str) -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=64).astype(np.float32)
    for length in (64, 37, 8):
        y = _jitted(11, 3, mode)(jnp.asarray(x), length)
        assert y.dtype == jnp.float32
        ref = _reference(x.astype(np.float64), length, 11, 3, mode)
        np.testing.assert_allclose(np.asarray(y)[:length], ref, atol=2e-5)


def test_short_clip_rule() -> None:
    assert effective_window(4, 11, 3) == (3, 2)
    assert effective_window(2, 11, 3) == (1, 0)
    x = jnp.asarray([1.0, 5.0, 2.0])
    y = _jitted(7, 2, "interp")(x, 2)
    np.testing.assert_array_equal(np.asarray(y), [1.0, 5.0, 0.0])  # w = 1: unchanged


def test_jit_matches_eager_and_vmap_matches_loop() -> None:
    rng = np.random.default_rng(2)
    x = jnp.asarray(rng.normal(size=(3, 20)).astype(np.float32))
    lengths = jnp.asarray([20, 12, 4])
    kw = dict(window=9, polyorder=2, mode="interp")
    batched = jax.jit(lambda a, b: batched_savgol_filter(a, b, **kw))(x, lengths)
    one = _jitted(9, 2, "interp")
    for i in range(3):  # vmap against a loop of single-clip calls
        np.testing.assert_allclose(
            np.asarray(batched[i]), np.asarray(one(x[i], lengths[i])), atol=1e-6
        )
    eager = savgol_filter(x[1], lengths[1], **kw)  # eager is slow to dispatch: one clip
    np.testing.assert_allclose(np.asarray(batched[1]), np.asarray(eager), atol=1e-6)


def test_second_call_same_bucket_does_not_retrace() -> None:
    traces = []

    def run(x, n):
        traces.append(1)  # runs only while tracing
        return batched_savgol_filter(x, n, window=7, polyorder=2)

    f = jax.jit(run)
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = jnp.asarray(rng.normal(size=(3, 24)).astype(np.float32))
        n = jnp.asarray(rng.integers(1, 25, size=3))
        f(x, n).block_until_ready()
    assert len(traces) == 1
    assert f._cache_size() == 1


def test_bad_static_args_name_the_field() -> None:
    with pytest.raises(ValueError, match="window"):
        savgol_filter(jnp.zeros(10), 10, window=4, polyorder=2)
    with pytest.raises(ValueError, match="polyorder"):
        savgol_filter(jnp.zeros(10), 10, window=5, polyorder=5)
    with pytest.raises(ValueError, match="mode"):
        savgol_filter(jnp.zeros(10), 10, window=5, polyorder=2, mode="reflect")


@settings(max_examples=20, deadline=None)
@given(
    coeffs=st.lists(st.floats(-2, 2), min_size=1, max_size=4),
    length=st.integers(9, 32),
    order=st.integers(0, 3),
)
def test_interp_preserves_polynomials_up_to_order(coeffs, length, order) -> None:
    coeffs = coeffs[: order + 1]
    with jax.enable_x64(True):
        t = np.arange(32) / 8.0
        x = np.polyval(coeffs, t)
        y = np.asarray(_jitted(9, order, "interp")(jnp.asarray(x), length))
    np.testing.assert_allclose(y[:length], x[:length], atol=1e-9 * (1 + np.abs(x).max()))
