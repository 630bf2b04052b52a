"""Cubic spline kernel: scipy CubicSpline agreement (natural, not-a-knot), knots, batching."""

from __future__ import annotations

from functools import cache, partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from egoloc_jax.kernels.spline import (
    SPLINE_BCS,
    batched_cubic_spline,
    cubic_spline,
    spline_eval,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

T = 24


@cache
def _fit(bc: str):
    return jax.jit(partial(cubic_spline, bc_type=bc))


@cache
def _eval(nu: int):
    return jax.jit(partial(spline_eval, nu=nu))


def _knots(rng: np.random.Generator, uniform: bool) -> np.ndarray:
    if uniform:
        return np.arange(T, dtype=np.float64)
    return np.cumsum(rng.uniform(0.1, 2.0, size=T))


@pytest.mark.parametrize("bc", SPLINE_BCS)
@pytest.mark.parametrize("uniform", [True, False])
def test_matches_scipy_float64(bc: str, uniform: bool) -> None:
    rng = np.random.default_rng(0)
    with jax.enable_x64(True):
        for length in (2, 3, 4, 5, 9, T):
            x = _knots(rng, uniform)
            y = rng.normal(size=T)
            sp = _fit(bc)(jnp.asarray(x), jnp.asarray(y), length)
            ref = CubicSpline(x[:length], y[:length], bc_type=bc)
            c = np.asarray(sp.c)
            assert c.dtype == np.float64
            np.testing.assert_allclose(c[:, : length - 1], ref.c, atol=1e-9, rtol=1e-9)
            assert np.all(c[:, length - 1 :] == 0)
            q = np.linspace(x[0] - 0.5, x[length - 1] + 0.5, 41)
            for nu in range(4):
                got = np.asarray(_eval(nu)(sp, jnp.asarray(q)))
                np.testing.assert_allclose(got, ref(q, nu), atol=1e-8, rtol=1e-8)


@pytest.mark.parametrize("bc", SPLINE_BCS)
def test_matches_scipy_float32(bc: str) -> None:
    rng = np.random.default_rng(1)
    x = np.arange(T, dtype=np.float32)
    y = rng.normal(size=T).astype(np.float32)
    sp = _fit(bc)(jnp.asarray(x), jnp.asarray(y), 17)
    assert sp.c.dtype == jnp.float32
    ref = CubicSpline(x[:17].astype(np.float64), y[:17].astype(np.float64), bc_type=bc)
    np.testing.assert_allclose(np.asarray(sp.c)[:, :16], ref.c, atol=5e-5)


def test_single_knot_is_constant() -> None:
    sp = _fit("natural")(jnp.arange(4.0), jnp.asarray([3.0, 9.0, 9.0, 9.0]), 1)
    np.testing.assert_allclose(np.asarray(_eval(0)(sp, jnp.asarray([0.0, 2.5]))), [3.0, 3.0])


def test_jit_matches_eager_and_vmap_matches_loop() -> None:
    rng = np.random.default_rng(2)
    x = jnp.tile(jnp.arange(T, dtype=jnp.float32), (3, 1))
    y = jnp.asarray(rng.normal(size=(3, T)).astype(np.float32))
    n = jnp.asarray([T, 7, 3])
    batched = jax.jit(partial(batched_cubic_spline, bc_type="not-a-knot"))(x, y, n)
    for i in range(3):
        one = _fit("not-a-knot")(x[i], y[i], n[i])
        np.testing.assert_allclose(np.asarray(batched.c[i]), np.asarray(one.c), atol=1e-6)
    eager = cubic_spline(x[1], y[1], n[1], bc_type="not-a-knot")
    np.testing.assert_allclose(np.asarray(batched.c[1]), np.asarray(eager.c), atol=1e-5)


def test_second_call_same_bucket_does_not_retrace() -> None:
    traces = []

    def run(x, y, n):
        traces.append(1)
        return batched_cubic_spline(x, y, n, bc_type="natural").c

    f = jax.jit(run)
    rng = np.random.default_rng(3)
    x = jnp.tile(jnp.arange(T, dtype=jnp.float32), (2, 1))
    for _ in range(3):
        y = jnp.asarray(rng.normal(size=(2, T)).astype(np.float32))
        f(x, y, jnp.asarray(rng.integers(2, T + 1, size=2))).block_until_ready()
    assert len(traces) == 1


def test_bad_bc_names_the_field() -> None:
    with pytest.raises(ValueError, match="bc_type"):
        cubic_spline(jnp.arange(4.0), jnp.zeros(4), 4, bc_type="clamped")


@settings(max_examples=20, deadline=None)
@given(
    steps=st.lists(st.floats(0.05, 3.0), min_size=T, max_size=T),
    values=st.lists(st.floats(-100, 100), min_size=T, max_size=T),
    length=st.integers(2, T),
    bc=st.sampled_from(SPLINE_BCS),
)
def test_passes_through_its_knots(steps, values, length, bc) -> None:
    with jax.enable_x64(True):
        x = jnp.asarray(np.cumsum(steps))
        y = jnp.asarray(values, dtype=jnp.float64)
        sp = _fit(bc)(x, y, length)
        got = np.asarray(_eval(0)(sp, x))
    np.testing.assert_allclose(got[:length], np.asarray(y)[:length], atol=1e-8)
