"""SE(3)/SO(3) maps against SciPy, round trips (hypothesis), small-angle branches and gradients."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from egoloc_jax.kernels.se3 import (
    compose,
    invert,
    orthonormalize,
    rotation_angle,
    se3_exp,
    se3_log,
    so3_exp,
    so3_log,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

# Jitted once: hypothesis calls these many times, and eager dispatch would dominate the test time.
_so3_exp, _so3_log = jax.jit(so3_exp), jax.jit(so3_log)
_se3_exp, _se3_log = jax.jit(se3_exp), jax.jit(se3_log)

vec3 = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array)


def _rotvec(direction: np.ndarray, angle: float) -> np.ndarray:
    n = np.linalg.norm(direction)
    return np.array([0.0, 0.0, angle]) if n < 1e-3 else direction / n * angle


@settings(max_examples=25, deadline=None)
@given(vec3, st.floats(0.0, 3.1))
def test_so3_exp_matches_scipy_and_log_inverts_it(direction: np.ndarray, angle: float) -> None:
    w = _rotvec(direction, angle)
    with jax.enable_x64(True):
        r = np.asarray(_so3_exp(jnp.asarray(w, jnp.float64)))
        np.testing.assert_allclose(r, Rotation.from_rotvec(w).as_matrix(), atol=1e-12)
        np.testing.assert_allclose(np.asarray(_so3_log(jnp.asarray(r))), w, atol=1e-9)
    r32 = _so3_exp(jnp.asarray(w, jnp.float32))
    assert r32.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(r32), Rotation.from_rotvec(w).as_matrix(), atol=2e-6)


@settings(max_examples=25, deadline=None)
@given(vec3, vec3, st.floats(0.0, 3.0))
def test_se3_log_exp_round_trip(v: np.ndarray, direction: np.ndarray, angle: float) -> None:
    xi = np.concatenate([v, _rotvec(direction, angle)])
    with jax.enable_x64(True):
        t = _se3_exp(jnp.asarray(xi))
        np.testing.assert_allclose(np.asarray(_se3_log(t)), xi, atol=1e-9)
        np.testing.assert_allclose(np.asarray(_se3_exp(_se3_log(t))), np.asarray(t), atol=1e-12)


def _left_jacobian(w: np.ndarray) -> np.ndarray:
    """V = I + (1 - cos t)/t^2 K + (t - sin t)/t^3 K^2, by SciPy's rotation and a dense
    quadrature of exp(s K) over s in [0, 1] (Simpson): a reference independent of either branch."""
    s = np.linspace(0.0, 1.0, 2001)
    mats = Rotation.from_rotvec(s[:, None] * w[None]).as_matrix()
    weights = np.ones_like(s)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
    return np.tensordot(weights, mats, axes=1) * (s[1] - s[0]) / 3.0


def test_se3_log_is_accurate_at_every_angle_in_both_dtypes() -> None:
    # The translation's D coefficient cancels twice in closed form; a switch to its series at
    # sqrt(eps) left float64 off by 4e-9 and float32 by 2e-4 at some angles in (1e-6, 3).
    rng = np.random.default_rng(3)
    for dtype, atol in ((jnp.float64, 1e-11), (jnp.float32, 2e-6)):
        with jax.enable_x64(dtype == jnp.float64):
            for angle in np.geomspace(1e-6, 3.0, 60):
                axis = rng.normal(size=3)
                w = axis / np.linalg.norm(axis) * angle
                v = rng.uniform(-1.0, 1.0, 3)
                t = np.eye(4)
                t[:3, :3] = Rotation.from_rotvec(w).as_matrix()
                t[:3, 3] = _left_jacobian(w) @ v
                xi = np.asarray(_se3_log(jnp.asarray(t, dtype)), np.float64)
                np.testing.assert_allclose(
                    xi, np.concatenate([v, w]), atol=atol, err_msg=str(angle)
                )


def test_log_of_scipy_rotations_near_pi() -> None:
    # The angle-axis formula is ill-conditioned at pi; the quaternion route is not.
    for angle in (np.pi - 1e-6, np.pi - 1e-3, 3.0):
        w = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]) * angle
        with jax.enable_x64(True):
            got = np.asarray(so3_log(jnp.asarray(Rotation.from_rotvec(w).as_matrix())))
        np.testing.assert_allclose(got, w, atol=1e-6)


def test_small_angle_branches_are_exact_and_differentiable() -> None:
    for dtype in (jnp.float32, jnp.float64):
        with jax.enable_x64(dtype == jnp.float64):
            scales = jnp.asarray([0.0, 1e-9, 1e-5, 1e-3], dtype)
            xis = jnp.asarray([0.1, -0.2, 0.3, 0.5, -0.4, 0.2], dtype)[None] * scales[:, None]
            backs = jax.jit(jax.vmap(lambda x: se3_log(se3_exp(x))))(xis)
            for xi, back in zip(xis, backs, strict=True):
                assert back.dtype == dtype
                tol = 1e-6 if dtype == jnp.float32 else 1e-14
                np.testing.assert_allclose(np.asarray(back), np.asarray(xi), atol=tol)
            grad = jax.jit(jax.grad(lambda x: jnp.sum(se3_log(se3_exp(x)) ** 2)))(
                jnp.zeros(6, dtype)
            )
            assert np.all(np.isfinite(np.asarray(grad)))
            jac = jax.jit(jax.jacfwd(se3_exp))(jnp.zeros(6, dtype))
            assert np.all(np.isfinite(np.asarray(jac)))


def test_compose_invert_orthonormalize() -> None:
    with jax.enable_x64(True):
        a = se3_exp(jnp.asarray([0.1, 0.2, -0.3, 0.4, 0.1, -0.2]))
        b = se3_exp(jnp.asarray([-0.5, 0.0, 0.2, -0.1, 0.3, 0.6]))
        np.testing.assert_allclose(np.asarray(compose(a, b)), np.asarray(a @ b), atol=1e-14)
        np.testing.assert_allclose(np.asarray(compose(a, invert(a))), np.eye(4), atol=1e-14)
        np.testing.assert_allclose(np.asarray(invert(a)), np.linalg.inv(np.asarray(a)), atol=1e-12)
        skewed = a.at[:3, :3].multiply(1.01)
        fixed = np.asarray(orthonormalize(skewed))
        np.testing.assert_allclose(fixed[:3, :3] @ fixed[:3, :3].T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(fixed, np.asarray(a), atol=1e-12)
        angle = float(rotation_angle(so3_exp(jnp.asarray([0.0, 1e-7, 0.0]))))
        assert abs(angle - 1e-7) < 1e-12
