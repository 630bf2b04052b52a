"""Anchor candidates around each speed minimum, their weights, and sampling with exclusion.

The paper (Sec. 3.3, weighted sampling): for each minimum take the ``N_ac`` frames nearest to it;
weight them ``softmax(-lambda * V)``; sample one; a sampled anchor leaves the pool.

Unit-free lambda: the weights use ``V / s`` where ``s`` is the clip's median valid speed (falling
back to the mean, then to 1, when the clip is mostly still), so the same clip in m/s, mm/s or
pixels/s gets the same weights. The default ``lam = 5`` means a candidate moving at the clip's
median speed weighs ``e^-5`` (0.7 %) of a still one; candidates near a minimum are usually well
below the median, so their weights stay graded rather than one-hot.

No minimum (monotonic speed): rows of uniform anchors ``spacing // 2 + k * spacing`` (spacing is
the grid's frame count ``N_adj**2``), ``N_ac`` anchors a row, weighted by the same rule.

Blind stretches (not in the paper): where the wrist was not observed for at least ``min_gap``
frames (the hand out of view, no depth), the trajectory there is an interpolation, its speed says
nothing and it has no minimum, so a contact made there would never be looked at. Such a stretch
gets rows of uniform anchors of its own (`gap_rows`), as a clip without minima does: their
windows step by ``N_adj**2 - 1`` frames, so that consecutive windows share a frame and every
transition from the frame before the stretch to the frame after it lies inside one of them.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from egoloc_jax.kernels._stats import masked_quantile
from egoloc_jax.kernels._types import Array, Bool, Float, Int, PRNGKey

__all__ = [
    "DEFAULT_LAMBDA",
    "Candidates",
    "anchor_candidates",
    "batched_anchor_candidates",
    "gap_row_count",
    "gap_rows",
    "nearest_frames",
    "sample_anchor",
    "softmax_weights",
    "speed_scale",
    "uniform_rows",
]

DEFAULT_LAMBDA = 5.0


class Candidates(NamedTuple):
    """Anchor candidates of one clip: one row per minimum (or uniform pool), ``K = N_ac``."""

    frames: Int[Array, "M K"]
    mask: Bool[Array, "M K"]
    weights: Float[Array, "M K"]
    row_mask: Bool[Array, " M"]
    used_uniform: Bool[Array, ""]


def speed_scale(speed: Float[Array, " T"], length: Int[Array, ""] | int) -> Float[Array, ""]:
    """The clip's speed unit: (lower) median valid |speed|, else mean, else 1 (module doc)."""
    speed = jnp.asarray(speed)
    valid = jnp.arange(speed.shape[0]) < length
    v = jnp.abs(speed)
    tiny = jnp.finfo(speed.dtype).tiny
    med = masked_quantile(v, valid, 0.5)
    mean = jnp.sum(jnp.where(valid, v, 0)) / jnp.maximum(jnp.sum(valid), 1)
    one = jnp.ones((), speed.dtype)
    return jnp.where(med > tiny, med, jnp.where(mean > tiny, mean, one))


def nearest_frames(
    t_star: Float[Array, ""], length: Int[Array, ""] | int, *, n_ac: int
) -> tuple[Int[Array, " K"], Bool[Array, " K"]]:
    """The ``n_ac`` distinct frames nearest ``t_star`` within ``[0, L-1]``, ascending.

    The nearest ``n`` integers to ``t`` are the run starting at ``floor(t - (n-1)/2 + 1/2)``;
    near a clip end the run is shifted inside. Clips shorter than ``n_ac`` mask the excess.
    """
    start = jnp.floor(t_star - (n_ac - 1) / 2 + 0.5).astype(jnp.int32)
    start = jnp.clip(start, 0, jnp.maximum(length - n_ac, 0))
    frames = start + jnp.arange(n_ac, dtype=jnp.int32)
    return frames, frames < length


def softmax_weights(
    v: Float[Array, " K"],
    mask: Bool[Array, " K"],
    scale: Float[Array, ""],
    *,
    lam: float = DEFAULT_LAMBDA,
) -> Float[Array, " K"]:
    """``softmax(-lam * v / scale)`` over the masked entries; masked entries weigh 0."""
    logits = jnp.where(mask, -lam * v / scale, -jnp.inf)
    m = jnp.max(logits)
    e = jnp.where(mask, jnp.exp(logits - jnp.where(jnp.isfinite(m), m, 0)), 0)
    total = jnp.sum(e)
    return jnp.where(total > 0, e / jnp.where(total > 0, total, 1), 0).astype(v.dtype)


def uniform_rows(
    length: Int[Array, ""] | int, *, max_rows: int, n_ac: int, spacing: int
) -> tuple[Int[Array, "M K"], Bool[Array, "M K"]]:
    """Uniform anchors ``spacing // 2 + k * spacing`` inside ``[0, L)``, ``n_ac`` a row."""
    if spacing < 1:
        raise ValueError(f"uniform_rows: spacing: must be >= 1, got {spacing!r}")
    k = jnp.arange(max_rows * n_ac, dtype=jnp.int32)
    first = jnp.minimum(spacing // 2, (jnp.asarray(length, jnp.int32) - 1) // 2)
    frames = first + k * spacing
    mask = frames < length
    return frames.reshape(max_rows, n_ac), mask.reshape(max_rows, n_ac)


def gap_row_count(num_frames: int, *, min_gap: int, n_ac: int, spacing: int) -> int:
    """Rows that `gap_rows` needs for any clip of ``num_frames`` frames (static).

    Stretches of at least ``min_gap`` frames are apart by an observed frame, so there are at most
    ``g = T // (min_gap + 1) + 1``; a stretch of L frames holds at most ``(L + 1) / step + 1``
    anchors, in at most ``anchors / n_ac + 1`` rows.
    """
    if min_gap < 1 or n_ac < 1 or spacing < 1:
        raise ValueError("gap_row_count: min_gap, n_ac and spacing must be >= 1")
    step = max(1, spacing - 1)
    g = num_frames // (min_gap + 1) + 1
    return -(-(num_frames + g) // (step * n_ac)) + 2 * g


def gap_rows(
    unobserved: Bool[Array, " T"],
    length: Int[Array, ""] | int,
    *,
    min_gap: int,
    max_rows: int,
    n_ac: int,
    spacing: int,
) -> tuple[Int[Array, "G K"], Bool[Array, "G K"]]:
    """Uniform anchor rows over each stretch of at least ``min_gap`` unobserved frames (module doc).

    A stretch ``[a, b]`` gets windows starting at ``a - 1 + k * step`` (``step = spacing - 1``)
    while the start is at most ``b``, anchored where `window_frames` puts a window's anchor
    (``(spacing - 1) // 2`` frames after its start, kept inside the clip); ``n_ac`` anchors a
    row, rows in time order, never two stretches in one row.
    """
    if min_gap < 1 or spacing < 1:
        raise ValueError("gap_rows: min_gap and spacing must be >= 1")
    unobserved = jnp.asarray(unobserved, bool)
    t_len = unobserved.shape[0]
    length = jnp.asarray(length, jnp.int32)
    t = jnp.arange(t_len, dtype=jnp.int32)
    u = unobserved & (t < length)
    prev = jnp.concatenate([jnp.zeros((1,), bool), u[:-1]])
    nxt = jnp.concatenate([u[1:], jnp.zeros((1,), bool)])
    run_end = jax.lax.cummin(jnp.where(u & ~nxt, t, t_len), reverse=True)
    long_start = u & ~prev & (run_end - t + 1 >= min_gap)
    # Frame t stands for the window that starts at t - 1; the last such window of a stretch
    # starts at its end b, so t runs to b + 1 and belongs to the latest long stretch started
    # at or before it.
    owner = jax.lax.cummax(jnp.where(long_start, t, -1))
    owner_end = jnp.where(owner >= 0, run_end[jnp.maximum(owner, 0)], -1)
    step = max(1, spacing - 1)
    half = (spacing - 1) // 2
    pos = t - owner
    is_anchor = (owner >= 0) & (pos % step == 0) & (t - 1 <= owner_end) & (t < length)
    anchor = jnp.clip(t - 1 + half, 0, length - 1)
    k = pos // step
    col = k % n_ac
    row = jnp.cumsum(is_anchor & (col == 0)) - 1
    keep = is_anchor & (row < max_rows)
    row = jnp.where(keep, row, max_rows)
    frames = jnp.zeros((max_rows, n_ac), jnp.int32).at[row, col].set(anchor, mode="drop")
    mask = jnp.zeros((max_rows, n_ac), bool).at[row, col].set(keep, mode="drop")
    return frames, mask


def anchor_candidates(
    minima_t: Float[Array, " M"],
    minima_mask: Bool[Array, " M"],
    speed: Float[Array, " T"],
    length: Int[Array, ""] | int,
    *,
    n_ac: int = 5,
    spacing: int = 4,
    lam: float = DEFAULT_LAMBDA,
    scale: Float[Array, ""] | None = None,
    unobserved: Bool[Array, " T"] | None = None,
    min_gap: int | None = None,
) -> Candidates:
    """Candidates and weights for one clip; uniform rows when there is no minimum.

    ``speed`` gives the V of each candidate frame (the dynamics pass the smoothed speed). With
    ``unobserved`` (the frames whose wrist was interpolated) and ``min_gap``, rows of `gap_rows`
    follow the minima's rows, ``gap_row_count`` of them; a clip without minima, whose uniform
    rows already span it, leaves them empty.
    """
    speed = jnp.asarray(speed)
    max_rows = minima_t.shape[0]
    length = jnp.asarray(length, jnp.int32)
    near, near_mask = jax.vmap(lambda t: nearest_frames(t, length, n_ac=n_ac))(minima_t)
    near_mask = near_mask & minima_mask[:, None]
    uni, uni_mask = uniform_rows(length, max_rows=max_rows, n_ac=n_ac, spacing=spacing)
    used_uniform = ~jnp.any(minima_mask)
    frames = jnp.where(used_uniform, uni, near)
    mask = jnp.where(used_uniform, uni_mask, near_mask)
    if unobserved is not None and min_gap is not None:
        rows = gap_row_count(speed.shape[0], min_gap=min_gap, n_ac=n_ac, spacing=spacing)
        g_frames, g_mask = gap_rows(
            unobserved, length, min_gap=min_gap, max_rows=rows, n_ac=n_ac, spacing=spacing
        )
        frames = jnp.concatenate([frames, g_frames])
        mask = jnp.concatenate([mask, g_mask & ~used_uniform])
    frames = jnp.where(mask, frames, 0)
    if scale is None:
        scale = speed_scale(speed, length)
    v = speed[frames]
    weights = jax.vmap(lambda vi, mi: softmax_weights(vi, mi, scale, lam=lam))(v, mask)
    return Candidates(
        frames=frames,
        mask=mask,
        weights=weights,
        row_mask=jnp.any(mask, axis=1),
        used_uniform=used_uniform,
    )


def batched_anchor_candidates(
    minima_t: Float[Array, "B M"],
    minima_mask: Bool[Array, "B M"],
    speed: Float[Array, "B T"],
    length: Int[Array, " B"],
    *,
    n_ac: int = 5,
    spacing: int = 4,
    lam: float = DEFAULT_LAMBDA,
) -> Candidates:
    """`anchor_candidates` over a batch of clips in one bucket."""
    return jax.vmap(
        lambda t, m, v, n: anchor_candidates(t, m, v, n, n_ac=n_ac, spacing=spacing, lam=lam)
    )(minima_t, minima_mask, speed, length)


def sample_anchor(
    key: PRNGKey, weights: Float[Array, " K"], available: Bool[Array, " K"]
) -> tuple[Int[Array, ""], Bool[Array, " K"]]:
    """Draw one candidate index with probability proportional to ``weights`` among ``available``.

    Returns the index and the pool without it. An empty pool (nothing available with positive
    weight) returns ``-1`` and the pool unchanged.
    """
    weights = jnp.asarray(weights)
    available = jnp.asarray(available, bool)
    p = jnp.where(available, weights, 0)
    ok = p > 0
    any_ok = jnp.any(ok)
    logits = jnp.where(ok, jnp.log(jnp.where(ok, p, 1)), -jnp.inf)
    # With an empty pool every logit is -inf; feed zeros so categorical stays defined.
    idx = jax.random.categorical(key, jnp.where(any_ok, logits, 0))
    idx = jnp.where(any_ok, idx, -1).astype(jnp.int32)
    k = jnp.arange(weights.shape[0])
    new_available = available & ~((k == idx) & any_ok)
    return idx, new_available
