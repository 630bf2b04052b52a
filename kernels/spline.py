"""Cubic interpolating spline over a padded set of knots, matching ``scipy.interpolate.CubicSpline``.

One clip is knots ``x[T]`` (strictly increasing over the first ``L``) and values ``y[T]``; only
the first ``L`` are used. The coefficients follow scipy's layout: ``c[:, i]`` is the polynomial
``c[0] s^3 + c[1] s^2 + c[2] s + c[3]`` with ``s = t - x[i]`` on segment ``i < L - 1``; columns
``i >= L - 1`` are 0. Both of scipy's common boundary conditions are provided:

- ``"not-a-knot"`` (scipy's default): with ``L == 3`` it is the parabola through the three points,
  and with ``L == 2`` the straight line, as scipy does;
- ``"natural"``: zero second derivative at both ends.

``L == 1`` (scipy refuses it) gives the constant ``y[0]``. The first derivatives at the knots
solve one tridiagonal system, of the bucket's full size ``T``: rows at ``i >= L`` are identity,
so padding never touches the valid part. ``lax.linalg.tridiagonal_solve`` does the solve (LAPACK
``gtsv`` with partial pivoting on the CPU).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from egoloc_jax.kernels._types import Array, Float, Int

__all__ = [
    "SPLINE_BCS",
    "CubicSplineCoef",
    "batched_cubic_spline",
    "cubic_spline",
    "spline_eval",
]

SPLINE_BCS = ("not-a-knot", "natural")


class CubicSplineCoef(NamedTuple):
    """A fitted spline: scipy-layout coefficients, the knots and the valid knot count."""

    c: Float[Array, "4 Tm1"]
    x: Float[Array, " T"]
    length: Int[Array, ""]


def cubic_spline(
    x: Float[Array, " T"],
    y: Float[Array, " T"],
    length: Int[Array, ""] | int,
    *,
    bc_type: str = "not-a-knot",
) -> CubicSplineCoef:
    """Fit the spline through ``(x[i], y[i])`` for ``i < length``. ``bc_type`` is static."""
    if bc_type not in SPLINE_BCS:
        raise ValueError(f"cubic_spline: bc_type: must be one of {SPLINE_BCS}, got {bc_type!r}")
    x = jnp.asarray(x)
    y = jnp.asarray(y)
    if x.ndim != 1 or x.shape != y.shape or x.shape[0] < 2:
        raise ValueError(
            f"cubic_spline: x, y: expected equal shapes [T] with T >= 2, got {x.shape}, {y.shape}"
        )
    dtype = jnp.result_type(x.dtype, y.dtype, jnp.float32)
    x = x.astype(dtype)
    y = y.astype(dtype)
    n = x.shape[0]
    length = jnp.clip(jnp.asarray(length, jnp.int32), 1, n)
    i = jnp.arange(n)
    one = jnp.ones((), dtype)

    # Segment widths and slopes; invalid segments get width 1 so nothing divides by zero.
    seg_ok = jnp.arange(n - 1) < length - 1
    dx = jnp.where(seg_ok, jnp.diff(x), one)
    slope = jnp.where(seg_ok, jnp.diff(y) / dx, 0)
    # Padded views so that row i can read dx[i-1], dx[i], dx[i+1] (and slopes) without bounds.
    dxp = jnp.concatenate([one[None], dx, one[None], one[None]])  # dxp[i+1] = dx[i]
    slp = jnp.concatenate([jnp.zeros((1,), dtype), slope, jnp.zeros((2,), dtype)])
    dx_prev, dx_cur = dxp[i], dxp[i + 1]
    sl_prev, sl_cur = slp[i], slp[i + 1]

    # Interior rows 1..L-2.
    dl = dx_cur
    d = 2 * (dx_prev + dx_cur)
    du = dx_prev
    b = 3 * (dx_cur * sl_prev + dx_prev * sl_cur)

    last = length - 1
    dx0, dx1 = dxp[1], dxp[2]
    sl0, sl1 = slp[1], slp[2]
    dxl1, dxl2 = dxp[last], dxp[jnp.maximum(last - 1, 0)]  # dx[L-2], dx[L-3]
    sll1, sll2 = slp[last], slp[jnp.maximum(last - 1, 0)]  # slope[L-2], slope[L-3]

    if bc_type == "natural":
        r0 = (0.0, 2 * dx0, dx0, 3 * (y[1] - y[0]))
        y_l1, y_l2 = y[last], y[jnp.maximum(last - 1, 0)]
        rl = (dxl1, 2 * dxl1, 0.0, 3 * (y_l1 - y_l2))
    else:
        span0 = dx0 + dx1
        b0 = ((dx0 + 2 * span0) * dx1 * sl0 + dx0**2 * sl1) / span0
        r0 = (0.0, dx1, span0, b0)
        spanl = dxl1 + dxl2
        bl = (dxl1**2 * sll2 + (2 * spanl + dxl1) * dxl2 * sll1) / spanl
        rl = (spanl, dxl2, 0.0, bl)
        # L == 3 with not-a-knot at both ends: scipy's parabola system.
        r0_3 = (0.0, one, one, 2 * sl0)
        rl_3 = (one, one, 0.0, 2 * sl1)
        r0 = tuple(jnp.where(length == 3, a3, a) for a, a3 in zip(r0, r0_3, strict=True))
        rl = tuple(jnp.where(length == 3, a3, a) for a, a3 in zip(rl, rl_3, strict=True))

    rows = (dl, d, du, b)
    out = []
    for k in range(4):
        v = jnp.where(i == 0, r0[k], rows[k])
        v = jnp.where(i == last, rl[k], v)
        out.append(v)
    dl, d, du, b = out
    # L == 2: the line (both bcs reduce to it); L == 1: constant. Rows i >= L: identity.
    short = length <= 2
    line_slope = jnp.where(length == 2, sl0, 0)
    pad = i >= length
    ident = pad | short
    dl = jnp.where(ident, 0, dl)
    du = jnp.where(ident, 0, du)
    d = jnp.where(ident, 1, d)
    b = jnp.where(pad, 0, jnp.where(short, line_slope, b))
    dl = dl.at[0].set(0)
    du = du.at[-1].set(0)
    s = jax.lax.linalg.tridiagonal_solve(dl, d, du, b[:, None].astype(dtype))[:, 0]

    t = (s[:-1] + s[1:] - 2 * slope) / dx
    c0 = t / dx
    c1 = (slope - s[:-1]) / dx - t
    c2 = s[:-1]
    c3 = y[:-1]
    c = jnp.stack([c0, c1, c2, c3])
    c = jnp.where(seg_ok[None, :], c, 0)
    # L == 1: the lone segment slot holds the constant so evaluation returns y[0].
    c = c.at[3, 0].set(jnp.where(length == 1, y[0], c[3, 0]))
    return CubicSplineCoef(c=c, x=x, length=length)


def spline_eval(
    spline: CubicSplineCoef, t: Float[Array, " N"], *, nu: int = 0
) -> Float[Array, " N"]:
    """Evaluate the spline (``nu=0``) or its ``nu``-th derivative (1, 2, 3) at times ``t``.

    Times outside the knots extrapolate the end segments, as scipy's ``extrapolate=True`` does.
    """
    if nu not in (0, 1, 2, 3):
        raise ValueError(f"spline_eval: nu: must be 0, 1, 2 or 3, got {nu!r}")
    c, x, length = spline
    t = jnp.asarray(t, x.dtype)
    n = x.shape[0]
    xs = jnp.where(jnp.arange(n) < length, x, jnp.inf)
    seg = jnp.searchsorted(xs, t, side="right") - 1
    seg = jnp.clip(seg, 0, jnp.maximum(length - 2, 0))
    s = t - x[seg]
    a, b2, c1, d0 = c[0, seg], c[1, seg], c[2, seg], c[3, seg]
    if nu == 0:
        return ((a * s + b2) * s + c1) * s + d0
    if nu == 1:
        return (3 * a * s + 2 * b2) * s + c1
    if nu == 2:
        return 6 * a * s + 2 * b2
    return 6 * a


def batched_cubic_spline(
    x: Float[Array, "B T"],
    y: Float[Array, "B T"],
    length: Int[Array, " B"],
    *,
    bc_type: str = "not-a-knot",
) -> CubicSplineCoef:
    """`cubic_spline` over a batch of clips in one length bucket."""
    return jax.vmap(lambda xi, yi, li: cubic_spline(xi, yi, li, bc_type=bc_type))(x, y, length)
