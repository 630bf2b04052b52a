"""Local minima of a fitted cubic spline, as a fixed-size padded set with a mask.

On each segment the derivative is a quadratic ``a s^2 + b s + c`` (``a = 3 c0``, ``b = 2 c1``,
``c = c2``). It has at most one root with positive curvature, the one where
``2 a s + b = +sqrt(b^2 - 4 a c)``; that root is computed in the cancellation-free form for the
sign of ``b``. A minimum must lie strictly inside the clip (``x[0] < t < x[L-1]``); segments own
their half-open interval ``[x_i, x_{i+1})``, so a root on a knot is counted once.

Two filters keep noise from breeding minima:

- ``min_prominence`` (unit-free): the rise from a minimum to the *higher* of its nearest maxima on
  either side (a clip end stands in for a missing maximum) must be at least
  ``min_prominence * scale``. ``scale`` defaults to the spread of the valid knot values (95th minus
  5th percentile, numpy's ``inverted_cdf``, floored at 1e-3 of their magnitude so a flat curve's rounding noise does not
  count), so the same curve in m/s or mm/s keeps the same minima. Taking the higher side
  keeps the first and last minimum of a slow plateau (the hand comes to rest, later sets off)
  while dropping the noise wiggles inside it.
- ``min_separation`` (knot units, frames in the dynamics): minima closer than this are merged
  greedily, lowest first, keeping the lower (in 4 parallel rounds: exact unless a chain of more
  than 4 successively lower minima lies each within the separation of the next).

At most ``max_minima`` (static) minima are returned, in time order; ``overflow`` says more were
found (the earliest are kept).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from egoloc_jax.kernels._stats import masked_quantile
from egoloc_jax.kernels._types import Array, Bool, Float
from egoloc_jax.kernels.spline import CubicSplineCoef

_MERGE_ROUNDS = 4

__all__ = ["Minima", "batched_spline_minima", "segment_extrema", "spline_minima"]


class Minima(NamedTuple):
    """Padded minima of one spline: times, values, prominences (in the curve's units), mask."""

    t: Float[Array, " M"]
    value: Float[Array, " M"]
    prominence: Float[Array, " M"]
    mask: Bool[Array, " M"]
    overflow: Bool[Array, ""]


def _poly(c: Float[Array, "4 S"], s: Float[Array, " S"]) -> Float[Array, " S"]:
    """Each segment's own polynomial at local offset ``s`` (no segment search needed)."""
    return ((c[0] * s + c[1]) * s + c[2]) * s + c[3]


def _knot_values(spline: CubicSplineCoef) -> Float[Array, " T"]:
    """Spline values at the knots: ``c[3]``, and the last segment's end for knot ``L - 1``."""
    c, x, length = spline
    last_seg = jnp.maximum(length - 2, 0)
    end = _poly(c[:, last_seg][:, None], (x[jnp.maximum(length - 1, 0)] - x[last_seg])[None])[0]
    y = jnp.concatenate([c[3], jnp.zeros((1,), c.dtype)])
    return jnp.where(jnp.arange(x.shape[0]) == length - 1, jnp.where(length == 1, c[3, 0], end), y)


def segment_extrema(
    spline: CubicSplineCoef,
) -> tuple[Float[Array, " S"], Bool[Array, " S"], Float[Array, " S"], Bool[Array, " S"]]:
    """Per segment: the interior minimum's time and mask, then the interior maximum's."""
    c, x, length = spline
    n_seg = c.shape[1]
    dtype = c.dtype
    a = 3 * c[0]
    b = 2 * c[1]
    cc = c[2]
    disc = b * b - 4 * a * cc
    has_root = disc > 0
    sq = jnp.sqrt(jnp.where(has_root, disc, 0))
    a_ok = a != 0
    safe_a = jnp.where(a_ok, a, 1)

    # Minimum: f'' = +sq.
    den_min = jnp.where(b > 0, b + sq, 1)
    u_min = jnp.where(b > 0, -2 * cc / den_min, (-b + sq) / (2 * safe_a))
    ok_min = has_root & ((b > 0) | a_ok)
    # Maximum: f'' = -sq.
    den_max = jnp.where(b < 0, -b + sq, 1)
    u_max = jnp.where(b < 0, 2 * cc / den_max, (-b - sq) / (2 * safe_a))
    ok_max = has_root & ((b < 0) | a_ok)

    seg = jnp.arange(n_seg)
    dx = jnp.where(seg < length - 1, x[1:] - x[:-1], jnp.ones((), dtype))
    in_clip = seg < length - 1

    def inside(u: Array) -> Array:
        lo = jnp.where(seg == 0, u > 0, u >= 0)
        return in_clip & lo & (u < dx)

    ok_min = ok_min & inside(u_min)
    ok_max = ok_max & inside(u_max)
    return x[:-1] + u_min, ok_min, x[:-1] + u_max, ok_max


def _knot_scale(spline: CubicSplineCoef) -> Float[Array, ""]:
    """95th minus 5th percentile (numpy's ``inverted_cdf``) of the valid knot values."""
    _, x, length = spline
    y = _knot_values(spline)
    valid = jnp.arange(x.shape[0]) < length
    hi = masked_quantile(y, valid, 0.95)
    lo = masked_quantile(y, valid, 0.05)
    # A flat curve has no spread; its float rounding must not pass for prominence.
    return jnp.maximum(hi - lo, 1e-3 * jnp.maximum(jnp.abs(hi), jnp.abs(lo)))


def spline_minima(
    spline: CubicSplineCoef,
    *,
    max_minima: int,
    min_prominence: float | Float[Array, ""] = 0.0,
    min_separation: float | Float[Array, ""] = 0.0,
    scale: Float[Array, ""] | None = None,
) -> Minima:
    """Interior local minima of one spline, filtered and padded to ``max_minima`` (static).

    ``min_prominence`` and ``min_separation`` may be traced (they set no shape).
    """
    if not isinstance(max_minima, int) or max_minima < 1:
        raise ValueError(f"spline_minima: max_minima: must be a positive int, got {max_minima!r}")
    c, x, length = spline
    dtype = c.dtype
    n_seg = c.shape[1]
    t_min, ok_min, t_max, ok_max = segment_extrema(spline)
    v_min = _poly(c, t_min - x[:-1])
    v_max = _poly(c, t_max - x[:-1])
    seg = jnp.arange(n_seg)

    # Nearest maximum on each side: in the same segment if it lies on that side, else the last
    # (first) segment before (after) holding one; a clip end when there is none.
    last_max = jax.lax.cummax(jnp.where(ok_max, seg, -1))
    next_max = jax.lax.cummin(jnp.where(ok_max, seg, n_seg), reverse=True)
    prev_seg = jnp.concatenate([jnp.full((1,), -1), last_max[:-1]])
    next_seg = jnp.concatenate([next_max[1:], jnp.full((1,), n_seg)])
    left = jnp.where(ok_max & (t_max < t_min), seg, prev_seg)
    right = jnp.where(ok_max & (t_max > t_min), seg, next_seg)
    y_start = c[3, 0]
    y_end = _knot_values(spline)[jnp.maximum(length - 1, 0)]
    v_left = jnp.where(left >= 0, v_max[jnp.clip(left, 0, n_seg - 1)], y_start)
    v_right = jnp.where(right < n_seg, v_max[jnp.clip(right, 0, n_seg - 1)], y_end)
    prom = jnp.maximum(v_left, v_right) - v_min

    if scale is None:
        scale = _knot_scale(spline)
    tiny = jnp.finfo(dtype).tiny
    keep = ok_min & (prom >= jnp.asarray(min_prominence, dtype) * jnp.maximum(scale, tiny))

    # Greedy merge, lowest first, over a compacted candidate set (a static bound, not frames).
    n_cand = min(n_seg, 2 * max_minima)
    (cand,) = jnp.nonzero(keep, size=n_cand, fill_value=0)
    cand_ok = jnp.arange(n_cand) < jnp.sum(keep)
    ct = t_min[cand]
    cv = jnp.where(cand_ok, v_min[cand], jnp.inf)
    mean_dx = (x[jnp.maximum(length - 1, 0)] - x[0]) / jnp.maximum(length - 1, 1)
    # A root on a knot may show up in both neighbouring segments in floating point: merge those.
    sep = jnp.maximum(jnp.asarray(min_separation, dtype), 1e-4 * mean_dx)
    # Greedy lowest-first merging, done in parallel rounds: a candidate is kept once no
    # undecided lower neighbour (within ``sep``) remains, and kept ones remove their neighbours.
    # Run to the end, this is exactly the sequential greedy result. The rounds are unrolled a
    # fixed ``_MERGE_ROUNDS`` times (a while loop under vmap cost more than the rest of the
    # kernel); a candidate still undecided then, at the end of a chain of more than that many
    # successively lower minima each within ``sep`` of the next, is dropped.
    idx = jnp.arange(n_cand)
    adj = (jnp.abs(ct[:, None] - ct[None, :]) < sep) & (idx[:, None] != idx[None, :])
    lower = (cv[None, :] < cv[:, None]) | (
        (cv[None, :] == cv[:, None]) & (idx[None, :] < idx[:, None])
    )
    blocks = adj & lower
    undecided, kept = cand_ok, jnp.zeros((n_cand,), bool)
    for _ in range(_MERGE_ROUNDS):  # static unroll over rounds, not frames
        newly = undecided & ~jnp.any(blocks & undecided[None, :], axis=1)
        killed = jnp.any(adj & newly[None, :], axis=1)
        undecided, kept = undecided & ~newly & ~killed, kept | newly

    (sel,) = jnp.nonzero(kept, size=max_minima, fill_value=0)
    n_kept = jnp.sum(kept)
    mask = jnp.arange(max_minima) < n_kept
    overflow = (n_kept > max_minima) | (jnp.sum(keep) > n_cand)
    src = cand[sel]
    zero = jnp.zeros((), dtype)
    return Minima(
        t=jnp.where(mask, t_min[src], zero),
        value=jnp.where(mask, v_min[src], zero),
        prominence=jnp.where(mask, prom[src], zero),
        mask=mask,
        overflow=overflow,
    )


def batched_spline_minima(
    spline: CubicSplineCoef,
    *,
    max_minima: int,
    min_prominence: float = 0.0,
    min_separation: float = 0.0,
) -> Minima:
    """`spline_minima` over a batch of splines (leading axis B on every field)."""
    return jax.vmap(
        lambda s: spline_minima(
            s,
            max_minima=max_minima,
            min_prominence=min_prominence,
            min_separation=min_separation,
        )
    )(spline)
