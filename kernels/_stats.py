"""Masked order statistics without sorting.

XLA's CPU sort costs tens of microseconds for a few hundred values, which dominated the speed
stage. A quantile by bisection on the value (a fixed number of counting passes, each a compare
and a sum over the clip) is several times cheaper and vmaps well. It returns the order statistic
numpy calls ``method="inverted_cdf"``: the smallest valid value ``x`` with at least
``ceil(q * n)`` valid values ``<= x``, to within ``(max - min) * 2**-iters``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from egoloc_jax.kernels._types import Array, Bool, Float

__all__ = ["masked_quantile"]


def masked_quantile(
    v: Float[Array, " T"], mask: Bool[Array, " T"], q: float, *, iters: int = 32
) -> Float[Array, ""]:
    """The ``q`` quantile (inverted CDF) of ``v[mask]``; 0 when nothing is valid."""
    dtype = v.dtype
    n = jnp.sum(mask)
    need = jnp.maximum(jnp.ceil(q * n), 1)
    lo = jnp.min(jnp.where(mask, v, jnp.inf))
    hi = jnp.max(jnp.where(mask, v, -jnp.inf))

    def body(_: int, bounds: tuple[Array, Array]) -> tuple[Array, Array]:
        a, b = bounds  # invariant: count(v <= a) < need <= count(v <= b)
        mid = a + (b - a) / 2
        ok = jnp.sum(mask & (v <= mid)) >= need
        return jnp.where(ok, a, mid), jnp.where(ok, mid, b)

    # Start below every value so count(v <= a) < need holds from the start.
    a0 = lo - 1 - jnp.abs(lo)
    a, b = jax.lax.fori_loop(0, iters, body, (a0, hi))
    # The answer lies in (a, b], an interval below the values' resolution: snap to the
    # smallest valid value above a, so the result is one of the inputs exactly.
    snapped = jnp.min(jnp.where(mask & (v > a), v, jnp.inf))
    out = jnp.where(jnp.isfinite(snapped), snapped, b)
    return jnp.where(n > 0, out, jnp.zeros((), dtype)).astype(dtype)
