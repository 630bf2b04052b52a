"""Spline minima: against a dense-sampling reference of scipy's CubicSpline, filters, padding."""

from __future__ import annotations

from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from egoloc_jax.kernels.minima import batched_spline_minima, spline_minima
from egoloc_jax.kernels.spline import batched_cubic_spline, cubic_spline
from scipy.interpolate import CubicSpline

T = 40
M = 16


@cache
def _jitted(bc: str, max_minima: int):
    # The filters are traced arguments, so one compile serves every setting (fewer compiles
    # keep the suite fast on a shared machine).
    def run(x, y, n, prominence, separation):
        sp = cubic_spline(x, y, n, bc_type=bc)
        return spline_minima(
            sp, max_minima=max_minima, min_prominence=prominence, min_separation=separation
        )

    return jax.jit(run)


def _minima(bc: str, prominence: float = 0.0, separation: float = 0.0, max_minima: int = M):
    f = _jitted(bc, max_minima)
    return lambda x, y, n: f(x, y, n, prominence, separation)


def _dense_reference(
    x: np.ndarray, y: np.ndarray, bc: str, prominence: float = 0.0, separation: float = 0.0
) -> np.ndarray:
    """Discrete minima of scipy's spline on a fine grid, then the same two filters."""
    cs = CubicSpline(x, y, bc_type=bc)
    g = np.linspace(x[0], x[-1], (len(x) - 1) * 400 + 1)
    v = cs(g)
    inner = np.arange(1, len(g) - 1)
    is_min = (v[inner] < v[inner - 1]) & (v[inner] <= v[inner + 1])
    is_max = (v[inner] > v[inner - 1]) & (v[inner] >= v[inner + 1])
    mins, maxs = inner[is_min], inner[is_max]
    q95, q5 = (np.quantile(y, q, method="inverted_cdf") for q in (0.95, 0.05))
    scale = max(q95 - q5, 1e-3 * max(abs(q95), abs(q5)))
    kept = []
    for m in mins:
        left = maxs[maxs < m]
        right = maxs[maxs > m]
        vl = v[left[-1]] if len(left) else v[0]
        vr = v[right[0]] if len(right) else v[-1]
        if max(vl, vr) - v[m] >= prominence * scale:
            kept.append(m)
    out: list[int] = []
    for m in sorted(kept, key=lambda i: v[i]):
        if all(abs(g[m] - g[o]) >= separation for o in out):
            out.append(m)
    return np.sort(g[out])


def _got(res) -> np.ndarray:
    return np.asarray(res.t)[np.asarray(res.mask)]


@pytest.mark.parametrize("bc", ["natural", "not-a-knot"])
def test_matches_dense_reference_float64(bc: str) -> None:
    rng = np.random.default_rng(0)
    with jax.enable_x64(True):
        f = _minima(bc)
        for _ in range(25):
            length = int(rng.integers(4, T + 1))
            x = np.arange(T, dtype=np.float64)
            y = rng.normal(size=T)
            got = _got(f(jnp.asarray(x), jnp.asarray(y), length))
            ref = _dense_reference(x[:length], y[:length], bc)
            assert got.shape == ref.shape
            np.testing.assert_allclose(got, ref, atol=2.0 / 400)


def test_matches_dense_reference_float32_nonuniform_knots() -> None:
    rng = np.random.default_rng(1)
    f = _minima("natural")
    for _ in range(15):
        x = np.cumsum(rng.uniform(0.3, 1.5, size=T)).astype(np.float32)
        y = rng.normal(size=T).astype(np.float32)
        got = _got(f(jnp.asarray(x), jnp.asarray(y), T))
        ref = _dense_reference(x.astype(np.float64), y.astype(np.float64), "natural")
        assert got.shape == ref.shape
        np.testing.assert_allclose(got, ref, atol=2.0 * 1.5 / 400 + 1e-4)


@pytest.mark.parametrize(("prominence", "separation"), [(0.2, 0.0), (0.0, 4.0), (0.15, 3.0)])
def test_filters_match_reference(prominence: float, separation: float) -> None:
    rng = np.random.default_rng(2)
    with jax.enable_x64(True):
        f = _minima("natural", prominence, separation)
        for _ in range(20):
            x = np.arange(T, dtype=np.float64)
            y = np.sin(x / 4.0) + 0.3 * rng.normal(size=T)
            got = _got(f(jnp.asarray(x), jnp.asarray(y), T))
            ref = _dense_reference(x, y, "natural", prominence, separation)
            assert got.shape == ref.shape
            np.testing.assert_allclose(got, ref, atol=2.0 / 400)


def test_prominence_is_unit_free() -> None:
    rng = np.random.default_rng(3)
    x = jnp.arange(T, dtype=jnp.float32)
    y = np.abs(np.sin(np.arange(T) / 5.0)) + 0.05 * rng.normal(size=T)
    f = _minima("natural", 0.1, 2.0)
    a = f(x, jnp.asarray(y, jnp.float32), T)
    b = f(x, jnp.asarray(1000.0 * y, jnp.float32), T)
    np.testing.assert_array_equal(np.asarray(a.mask), np.asarray(b.mask))
    np.testing.assert_allclose(np.asarray(a.t), np.asarray(b.t), atol=1e-3)


def test_monotonic_and_interior_only() -> None:
    f = _minima("natural")
    x = jnp.arange(T, dtype=jnp.float32)
    res = f(x, jnp.linspace(5.0, 0.0, T), T)  # strictly decreasing: minimum only at the end
    assert not bool(jnp.any(res.mask))
    res = f(x, (x - 10.0) ** 2, T)
    np.testing.assert_allclose(_got(res), [10.0], atol=1e-4)


def test_padding_and_overflow() -> None:
    x = jnp.arange(T, dtype=jnp.float32)
    y = jnp.cos(jnp.pi * x / 2.0)  # a minimum every 4 frames: 9 or 10 of them
    res = _minima("natural", max_minima=4)(x, y, T)
    assert bool(res.overflow)
    assert np.asarray(res.mask).tolist() == [True] * 4
    got = _got(res)
    assert np.all(np.diff(got) > 0) and got[0] == pytest.approx(2.0, abs=0.05)
    res = _minima("natural")(x, y, 12)  # inside [0, 11]: minima at 2, 6, 10
    np.testing.assert_allclose(_got(res), [2.0, 6.0, 10.0], atol=0.05)
    assert np.all(np.asarray(res.t)[~np.asarray(res.mask)] == 0)


def test_vmap_matches_loop_and_no_retrace() -> None:
    traces = []

    def run(x, y, n):
        traces.append(1)
        sp = batched_cubic_spline(x, y, n, bc_type="natural")
        return batched_spline_minima(sp, max_minima=M, min_prominence=0.1, min_separation=2.0)

    f = jax.jit(run)
    rng = np.random.default_rng(4)
    x = jnp.tile(jnp.arange(T, dtype=jnp.float32), (3, 1))
    single = _minima("natural", 0.1, 2.0)  # a loop of single-clip calls
    for _ in range(2):
        y = jnp.asarray(rng.normal(size=(3, T)).astype(np.float32))
        n = jnp.asarray(rng.integers(4, T + 1, size=3))
        res = f(x, y, n)
        for i in range(3):
            one = single(x[i], y[i], n[i])
            np.testing.assert_array_equal(np.asarray(res.mask[i]), np.asarray(one.mask))
            np.testing.assert_allclose(np.asarray(res.t[i]), np.asarray(one.t), atol=1e-4)
    assert len(traces) == 1


def test_bad_max_minima_names_the_field() -> None:
    with pytest.raises(ValueError, match="max_minima"):
        _jitted("natural", 0)(jnp.arange(5.0), jnp.zeros(5), 5, 0.0, 0.0)


def test_merge_is_greedy_lowest_first() -> None:
    # Minima near 5 (lowest), 8 and 11 (highest): with separation 4 the greedy merge keeps 5,
    # drops 8 (too close to 5) and so keeps 11 (6 frames from 5), where a plain "lowest of its
    # neighbourhood" rule would drop 11 too.
    y = np.full(T, 3.0, np.float32)
    y[4:13] = [2.0, 0.0, 2.0, 2.0, 1.0, 2.0, 2.0, 1.5, 2.0]
    res = _minima("natural", 0.0, 4.0)(jnp.arange(T, dtype=jnp.float32), jnp.asarray(y), T)
    low = _got(res)[np.asarray(res.value)[np.asarray(res.mask)] < 2.5]  # not the flat ripple
    np.testing.assert_allclose(low, [5.0, 11.0], atol=0.3)
