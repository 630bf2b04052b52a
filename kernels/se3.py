"""SE(3) and SO(3) as pure functions over 4x4 / 3x3 matrices and 6-vector tangents.

Tangent order is (vx, vy, vz, wx, wy, wz): translation first, then rotation (as in jaxlie). The
exponential and logarithm carry Taylor branches near zero angle whose thresholds follow the dtype, and
use the "double where" so that gradients stay finite at zero (the pose graph differentiates them).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

__all__ = [
    "compose",
    "hat",
    "invert",
    "matrix_to_quaternion",
    "orthonormalize",
    "quaternion_to_matrix",
    "rotation_angle",
    "se3_exp",
    "se3_log",
    "so3_exp",
    "so3_log",
    "transform_points",
    "vee",
]


def _small_angle_tol(dtype: jnp.dtype) -> float:
    # Branch on theta^2 below sqrt(eps): the Taylor series used there is accurate to O(theta^6),
    # far below eps, while the closed forms lose digits to cancellation below it.
    return float(jnp.finfo(dtype).eps) ** 0.5


def hat(w: Float[Array, " 3"]) -> Float[Array, "3 3"]:
    """Skew-symmetric matrix with hat(w) @ x == cross(w, x)."""
    z = jnp.zeros_like(w[0])
    return jnp.stack(
        [
            jnp.stack([z, -w[2], w[1]]),
            jnp.stack([w[2], z, -w[0]]),
            jnp.stack([-w[1], w[0], z]),
        ]
    )


def vee(m: Float[Array, "3 3"]) -> Float[Array, " 3"]:
    """Inverse of hat on the skew part of m."""
    return 0.5 * jnp.stack([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


def _exp_coeffs(theta2: Float[Array, ""]) -> tuple[Array, Array, Array]:
    """A = sin t / t, B = (1 - cos t) / t^2, C = (t - sin t) / t^3, safe at t = 0."""
    small = theta2 < _small_angle_tol(theta2.dtype)
    t2 = jnp.where(small, jnp.ones_like(theta2), theta2)  # the double where keeps gradients finite
    t = jnp.sqrt(t2)
    s, c = jnp.sin(t), jnp.cos(t)
    a = jnp.where(small, 1.0 - theta2 / 6.0 + theta2**2 / 120.0, s / t)
    b = jnp.where(small, 0.5 - theta2 / 24.0 + theta2**2 / 720.0, (1.0 - c) / t2)
    cc = jnp.where(small, 1.0 / 6.0 - theta2 / 120.0 + theta2**2 / 5040.0, (t - s) / (t2 * t))
    return a, b, cc


def so3_exp(w: Float[Array, " 3"]) -> Float[Array, "3 3"]:
    """Rotation matrix of the rotation vector w (Rodrigues)."""
    theta2 = jnp.sum(w * w)
    a, b, _ = _exp_coeffs(theta2)
    k = hat(w)
    return jnp.eye(3, dtype=w.dtype) + a * k + b * (k @ k)


def matrix_to_quaternion(r: Float[Array, "3 3"]) -> Float[Array, " 4"]:
    """Unit quaternion (w, x, y, z) with w >= 0, by Shepperd's method (stable for every angle)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    # Four candidate formulas, each well-conditioned when its own pivot is the largest.
    cands = jnp.stack(
        [
            jnp.stack([1.0 + tr, r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]),
            jnp.stack(
                [r[2, 1] - r[1, 2], 1.0 + 2 * r[0, 0] - tr, r[0, 1] + r[1, 0], r[0, 2] + r[2, 0]]
            ),
            jnp.stack(
                [r[0, 2] - r[2, 0], r[0, 1] + r[1, 0], 1.0 + 2 * r[1, 1] - tr, r[1, 2] + r[2, 1]]
            ),
            jnp.stack(
                [r[1, 0] - r[0, 1], r[0, 2] + r[2, 0], r[1, 2] + r[2, 1], 1.0 + 2 * r[2, 2] - tr]
            ),
        ]
    )
    pivots = jnp.stack([tr, r[0, 0], r[1, 1], r[2, 2]])
    q = cands[jnp.argmax(pivots)]
    q = q / jnp.linalg.norm(q)
    return jnp.where(q[0] < 0, -q, q)


def quaternion_to_matrix(q: Float[Array, " 4"]) -> Float[Array, "3 3"]:
    """Rotation matrix of a quaternion (w, x, y, z); normalises q first."""
    q = q / jnp.linalg.norm(q)
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]),
        ]
    )


def orthonormalize(t: Float[Array, "4 4"]) -> Float[Array, "4 4"]:
    """The rigid transform whose rotation is the nearest (polar factor) to t's 3x3 block.

    Chained float32 products drift off SO(3); `invert` assumes R^-1 = R^T, so an unprojected chain
    feeds its own error back (a constant-velocity prediction doubles it each frame). Newton's
    iteration R <- (R + R^-T) / 2 converges quadratically; three steps take a 1% deviation to
    round-off.
    """
    m = t[:3, :3]
    for _ in range(3):
        c0, c1, c2 = m[:, 0], m[:, 1], m[:, 2]
        cof = jnp.stack([jnp.cross(c1, c2), jnp.cross(c2, c0), jnp.cross(c0, c1)], axis=1)
        det = jnp.dot(c0, jnp.cross(c1, c2))
        m = 0.5 * (m + cof / det)
    return _assemble(m, t[:3, 3])


def so3_log(r: Float[Array, "3 3"]) -> Float[Array, " 3"]:
    """Rotation vector of a rotation matrix, angle in [0, pi]."""
    q = matrix_to_quaternion(r)
    qw, qv = q[0], q[1:]
    n2 = jnp.sum(qv * qv)
    small = n2 < _small_angle_tol(r.dtype)
    n2_safe = jnp.where(small, jnp.ones_like(n2), n2)
    n = jnp.sqrt(n2_safe)
    # theta = 2 atan2(|v|, w); near zero, 2 atan(n/w)/n = (2/w)(1 - n^2/(3 w^2) + ...)
    scale = jnp.where(
        small,
        (2.0 / qw) * (1.0 - n2 / (3.0 * qw * qw)),
        2.0 * jnp.arctan2(n, qw) / n,
    )
    return scale * qv


def se3_exp(xi: Float[Array, " 6"]) -> Float[Array, "4 4"]:
    """4x4 transform of a tangent (v, w)."""
    v, w = xi[:3], xi[3:]
    theta2 = jnp.sum(w * w)
    a, b, c = _exp_coeffs(theta2)
    k = hat(w)
    k2 = k @ k
    eye = jnp.eye(3, dtype=xi.dtype)
    rot = eye + a * k + b * k2
    left_jac = eye + b * k + c * k2
    return _assemble(rot, left_jac @ v)


def se3_log(t: Float[Array, "4 4"]) -> Float[Array, " 6"]:
    """Tangent (v, w) of a 4x4 rigid transform."""
    rot, trans = t[:3, :3], t[:3, 3]
    w = so3_log(rot)
    theta2 = jnp.sum(w * w)
    # V^-1 = I - K/2 + D K^2, D = (1 - (t sin t) / (2 (1 - cos t))) / t^2. The closed form cancels
    # twice (1 - cos t, then 1 - ~1), so D comes out with a relative error of about eps / t^4
    # and the translation with eps / (12 t^2); the series 1/12 + t^2/720 + t^4/30240 errs by
    # about t^8 / 1.2e6 there. The two meet near t^2 = (1e5 eps)^(1/5): about 0.41 in float32
    # and 0.0077 in float64, where both are near eps. The shared sqrt(eps) switch left float64
    # translations off by 1e-9 just above it.
    small = theta2 < (1e5 * float(jnp.finfo(t.dtype).eps)) ** 0.2
    t2 = jnp.where(small, jnp.ones_like(theta2), theta2)
    th = jnp.sqrt(t2)
    d = jnp.where(
        small,
        1.0 / 12.0 + theta2 / 720.0 + theta2 * theta2 / 30240.0,
        (1.0 - th * jnp.sin(th) / (2.0 * (1.0 - jnp.cos(th)))) / t2,
    )
    k = hat(w)
    inv_left_jac = jnp.eye(3, dtype=t.dtype) - 0.5 * k + d * (k @ k)
    return jnp.concatenate([inv_left_jac @ trans, w])


def _assemble(rot: Float[Array, "3 3"], trans: Float[Array, " 3"]) -> Float[Array, "4 4"]:
    top = jnp.concatenate([rot, trans[:, None]], axis=1)
    bottom = jnp.concatenate([jnp.zeros((1, 3), rot.dtype), jnp.ones((1, 1), rot.dtype)], axis=1)
    return jnp.concatenate([top, bottom], axis=0)


def compose(a: Float[Array, "4 4"], b: Float[Array, "4 4"]) -> Float[Array, "4 4"]:
    """a then b applied first: compose(a, b) @ p == a @ (b @ p)."""
    return _assemble(a[:3, :3] @ b[:3, :3], a[:3, :3] @ b[:3, 3] + a[:3, 3])


def invert(t: Float[Array, "4 4"]) -> Float[Array, "4 4"]:
    """Inverse of a rigid transform, exact (no general matrix inverse)."""
    rt = t[:3, :3].T
    return _assemble(rt, -(rt @ t[:3, 3]))


def transform_points(t: Float[Array, "4 4"], p: Float[Array, "N 3"]) -> Float[Array, "N 3"]:
    """Apply a rigid transform to row points."""
    return p @ t[:3, :3].T + t[:3, 3]


def rotation_angle(r: Float[Array, "3 3"]) -> Float[Array, ""]:
    """Angle of a rotation in radians, in [0, pi], accurate for small angles too."""
    return jnp.linalg.norm(so3_log(r))
