"""Savitzky-Golay smoothing of a padded 1D signal, matching ``scipy.signal.savgol_filter``.

One clip is a padded bucket ``x[T]`` with a valid length ``L <= T``. The first ``L`` outputs equal
``scipy.signal.savgol_filter(x[:L], window, polyorder, mode=mode)``; outputs at ``t >= L`` are 0.
Because ``L`` is traced, edge handling follows it at run time: the coefficients of every window
size that may be needed are tables built once per static ``(window, polyorder)`` at trace time,
and the kernel gathers from them by ``L``.

Short clips (``L < window``): the window shrinks to the largest odd size ``w <= L`` and the order
to ``min(polyorder, w - 1)``, so the output equals ``savgol_filter(x[:L], w, min(polyorder, w-1))``
(scipy itself refuses ``interp`` with ``L < window``). With ``L <= 2`` that is ``w = 1``: the input
is returned unchanged. Only ``deriv=0`` (smoothing) is provided; the dynamics need no more.
"""

from __future__ import annotations

from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np
from egoloc_jax.kernels._types import Array, Float, Int

__all__ = ["SAVGOL_MODES", "batched_savgol_filter", "effective_window", "savgol_filter"]

SAVGOL_MODES = ("interp", "mirror", "nearest", "constant", "wrap")


def _check_static(window: int, polyorder: int, mode: str) -> None:
    if not isinstance(window, int) or window < 1 or window % 2 == 0:
        raise ValueError(f"savgol_filter: window: must be a positive odd int, got {window!r}")
    if not isinstance(polyorder, int) or not 0 <= polyorder < window:
        raise ValueError(
            f"savgol_filter: polyorder: must be an int in [0, window), got {polyorder!r}"
        )
    if mode not in SAVGOL_MODES:
        raise ValueError(f"savgol_filter: mode: must be one of {SAVGOL_MODES}, got {mode!r}")


def effective_window(length: int, window: int, polyorder: int) -> tuple[int, int]:
    """The (window, polyorder) actually used for a clip of ``length`` samples (see module doc)."""
    w = min(window, length if length % 2 == 1 else length - 1)
    w = max(w, 1)
    return w, min(polyorder, w - 1)


@lru_cache(maxsize=64)
def _tables(window: int, polyorder: int) -> tuple[np.ndarray, np.ndarray]:
    """Float64 coefficient tables for every odd window size up to ``window``.

    Returns ``centre[j, k]`` (correlation weights for window ``2j+1``, centred in ``window``
    slots) and ``hat[j, r, k]`` (the least-squares hat matrix of window ``2j+1``, padded to
    ``window x window``): fitting the polynomial to a window and evaluating it at row ``r`` is
    what scipy's ``interp`` mode does at the edges.
    """
    half = window // 2
    nw = half + 1
    centre = np.zeros((nw, window))
    hat = np.zeros((nw, window, window))
    for j in range(nw):
        w = 2 * j + 1
        p = min(polyorder, w - 1)
        z = np.arange(w, dtype=np.float64) - j
        # Scale positions to [-1, 1] so the Vandermonde stays well conditioned for wide windows.
        a = np.vander(z / max(j, 1), p + 1, increasing=True)
        h = a @ np.linalg.pinv(a)
        hat[j, :w, :w] = h
        centre[j, half - j : half + j + 1] = h[j]
    return centre, hat


def _extend_index(j: Int[Array, " N"], length: Int[Array, ""], mode: str) -> Int[Array, " N"]:
    """Map positions outside ``[0, L)`` back inside, as scipy.ndimage's boundary modes do."""
    if mode == "mirror":
        period = jnp.maximum(2 * (length - 1), 1)
        m = jnp.mod(j, period)
        idx = jnp.where(m < length, m, period - m)
        return jnp.where(length == 1, 0, idx)
    if mode == "wrap":
        return jnp.mod(j, length)
    # nearest, constant (masked by the caller) and interp (edges replaced afterwards)
    return jnp.clip(j, 0, length - 1)


def savgol_filter(
    x: Float[Array, " T"],
    length: Int[Array, ""] | int,
    *,
    window: int,
    polyorder: int,
    mode: str = "interp",
    cval: float = 0.0,
) -> Float[Array, " T"]:
    """Smooth one padded signal; see the module docstring for the contract.

    ``window``, ``polyorder`` and ``mode`` are static. ``length`` may be traced.
    """
    _check_static(window, polyorder, mode)
    x = jnp.asarray(x)
    if x.ndim != 1:
        raise ValueError(f"savgol_filter: x: expected shape [T], got {x.shape}")
    dtype = x.dtype if jnp.issubdtype(x.dtype, jnp.floating) else jnp.float32
    x = x.astype(dtype)
    t_len = x.shape[0]
    half = window // 2
    length = jnp.clip(jnp.asarray(length, jnp.int32), 1, t_len)

    centre_np, hat_np = _tables(window, polyorder)
    centre = jnp.asarray(centre_np, dtype)
    hat = jnp.asarray(hat_np, dtype)
    # Index of the effective (odd) window: w_eff = 2*j + 1.
    w_eff = jnp.minimum(window, jnp.where(length % 2 == 1, length, length - 1))
    j = (w_eff - 1) // 2
    coef = centre[j]  # [window], zero outside the effective window

    # Extended signal e[i] = x_ext[i - half] for i in [0, T + 2*half): one gather, then static
    # shifted slices implement the correlation.
    pos = jnp.arange(t_len + 2 * half) - half
    src = _extend_index(pos, length, mode)
    e = x[src]
    if mode == "constant":
        e = jnp.where((pos >= 0) & (pos < length), e, jnp.asarray(cval, dtype))
    y = jnp.zeros((t_len,), dtype)
    for k in range(window):  # static unroll over the window taps, not over frames
        y = y + coef[k] * e[k : k + t_len]

    t = jnp.arange(t_len)
    if mode == "interp":
        h = hat[j]  # [window, window]
        kk = jnp.arange(window)
        left_x = x[jnp.clip(kk, 0, length - 1)]
        right_start = length - w_eff
        right_x = x[jnp.clip(right_start + kk, 0, length - 1)]
        left_vals = h @ left_x  # value of the first window's fit at rows 0..window-1
        right_vals = h @ right_x
        left_row = jnp.clip(t, 0, window - 1)
        right_row = jnp.clip(t - right_start, 0, window - 1)
        y = jnp.where(t < j, left_vals[left_row], y)
        y = jnp.where((t >= length - j) & (t < length), right_vals[right_row], y)
    return jnp.where(t < length, y, jnp.zeros((), dtype))


def batched_savgol_filter(
    x: Float[Array, "B T"],
    length: Int[Array, " B"],
    *,
    window: int,
    polyorder: int,
    mode: str = "interp",
    cval: float = 0.0,
) -> Float[Array, "B T"]:
    """`savgol_filter` over a batch of clips in one length bucket."""
    return jax.vmap(
        lambda xi, li: savgol_filter(
            xi, li, window=window, polyorder=polyorder, mode=mode, cval=cval
        )
    )(x, length)
