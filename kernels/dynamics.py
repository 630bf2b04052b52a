"""Hand dynamics of one clip, chained: speed, smoothing, spline, minima, anchor candidates.

`clip_dynamics` takes a padded wrist trajectory ``[T, D]`` (D = 3: the global wrist in metres;
D = 2: the image-plane wrist in pixels, the paper's SASS-2D mode), its per-frame validity and its
valid length. Invalid frames are first filled (linear, held at the ends; idempotent on an
already filled trajectory). The spline's knots are frame indices, so minimum times, separations
and candidates are all in frames.

Defaults and why:

- Savitzky-Golay order 2 and a window of about half a second of frames (odd, at least
  ``polyorder + 3``): at 30 fps that is 15 frames, at 5 fps the floor of 5. Half a second is
  shorter than a reach (about a second) so the minima between movements survive, and longer than
  the depth jitter's frame-to-frame period. `default_window` computes it.
- A natural spline (no invented curvature at the clip ends, where not-a-knot can add a
  spurious extremum).
- ``min_prominence = 0.1`` of the smoothed speed's 5-95 % spread, ``min_separation`` 0.25 s
  (at least one frame): see `minima` for the rules.
- ``n_ac = 5``, ``n_adj = 2`` (uniform spacing 4 frames), ``lam = 5``: the paper's N_ac and best
  N_adj; lambda as documented in `sampling`.
- ``gap_min_s = 1``: a stretch of at least a second (and two grids' frames) whose wrist was
  interpolated gets uniform anchor rows after the minima's (`sampling.gap_rows`; not in the
  paper): a hand out of view has no speed minimum there. None leaves them out.

``status`` is a bitmask (0 = ok): `STATUS_NO_DATA` no valid frame, `STATUS_SHORT` fewer than 4
frames (no minimum can be interior), `STATUS_UNIFORM` no minimum so uniform candidates,
`STATUS_OVERFLOW` more minima than ``max_minima`` (the earliest kept), `STATUS_GAP_ROWS` uniform
rows were added over a stretch without wrist observations.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from egoloc_jax.kernels._types import Array, Bool, Float, Int
from egoloc_jax.kernels.minima import spline_minima
from egoloc_jax.kernels.sampling import DEFAULT_LAMBDA, anchor_candidates
from egoloc_jax.kernels.savgol import savgol_filter
from egoloc_jax.kernels.speed import speed as wrist_speed
from egoloc_jax.kernels.spline import cubic_spline
from egoloc_jax.kernels.trajectory import fill_gaps

__all__ = [
    "STATUS_GAP_ROWS",
    "STATUS_NO_DATA",
    "STATUS_OK",
    "STATUS_OVERFLOW",
    "STATUS_SHORT",
    "STATUS_UNIFORM",
    "ClipDynamics",
    "batched_dynamics",
    "clip_dynamics",
    "default_separation",
    "default_window",
]

STATUS_OK = 0
STATUS_NO_DATA = 1
STATUS_SHORT = 2
STATUS_UNIFORM = 4
STATUS_OVERFLOW = 8
STATUS_GAP_ROWS = 16


class ClipDynamics(NamedTuple):
    """Per-clip dynamics; M = ``max_minima`` rows (then `sampling.gap_row_count` rows when
    ``gap_min_s`` is set), K = ``n_ac`` candidates a row."""

    speed: Float[Array, " T"]
    speed_smooth: Float[Array, " T"]
    minima_t: Float[Array, " M"]
    minima_mask: Bool[Array, " M"]
    candidates: Int[Array, "M K"]
    candidate_mask: Bool[Array, "M K"]
    weights: Float[Array, "M K"]
    used_uniform: Bool[Array, ""]
    interpolated: Bool[Array, " T"]
    status: Int[Array, ""]


def default_window(fps: float, polyorder: int = 2) -> int:
    """About half a second of frames, odd, and at least ``polyorder + 3``."""
    w = max(round(0.5 * fps), polyorder + 3)
    return w if w % 2 == 1 else w + 1


def default_min_gap(fps: float, gap_min_s: float, n_adj: int) -> int:
    """Frames of the shortest stretch that gets uniform rows: gap_min_s, and two grids at least."""
    return max(2 * n_adj * n_adj, round(gap_min_s * fps))


def default_separation(fps: float) -> float:
    """0.25 s in frames, at least one frame."""
    return max(1.0, 0.25 * fps)


def clip_dynamics(
    wrist: Float[Array, "T D"],
    valid: Bool[Array, " T"],
    length: Int[Array, ""] | int,
    *,
    fps: float,
    window: int | None = None,
    polyorder: int = 2,
    mode: str = "interp",
    bc_type: str = "natural",
    n_ac: int = 5,
    max_minima: int = 32,
    min_prominence: float = 0.1,
    min_separation: float | None = None,
    n_adj: int = 2,
    lam: float = DEFAULT_LAMBDA,
    gap_min_s: float | None = 1.0,
) -> ClipDynamics:
    """Speed, smoothed speed, minima and weighted anchor candidates of one clip (see module doc)."""
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"clip_dynamics: fps: must be a positive number, got {fps!r}")
    wrist = jnp.asarray(wrist)
    if wrist.ndim != 2 or wrist.shape[1] not in (2, 3):
        raise ValueError(f"clip_dynamics: wrist: expected shape [T, 2|3], got {wrist.shape}")
    if window is None:
        window = default_window(fps, polyorder)
    if min_separation is None:
        min_separation = default_separation(fps)
    t_len = wrist.shape[0]
    dtype = wrist.dtype
    length = jnp.clip(jnp.asarray(length, jnp.int32), 1, t_len)

    traj = fill_gaps(wrist, jnp.asarray(valid, bool), length)
    v = wrist_speed(traj.points, length, fps=fps)
    vs = savgol_filter(v, length, window=window, polyorder=polyorder, mode=mode)
    knots = jnp.arange(t_len, dtype=dtype)
    spline = cubic_spline(knots, vs, length, bc_type=bc_type)
    minima = spline_minima(
        spline,
        max_minima=max_minima,
        min_prominence=min_prominence,
        min_separation=min_separation,
    )
    min_gap = None if gap_min_s is None else default_min_gap(fps, gap_min_s, n_adj)
    cand = anchor_candidates(
        minima.t,
        minima.mask,
        vs,
        length,
        n_ac=n_ac,
        spacing=n_adj * n_adj,
        lam=lam,
        unobserved=traj.interpolated,
        min_gap=min_gap,
    )
    gap_used = jnp.any(cand.row_mask[max_minima:])
    status = (
        jnp.where(traj.has_data, 0, STATUS_NO_DATA)
        | jnp.where(length < 4, STATUS_SHORT, 0)
        | jnp.where(cand.used_uniform, STATUS_UNIFORM, 0)
        | jnp.where(minima.overflow, STATUS_OVERFLOW, 0)
        | jnp.where(gap_used, STATUS_GAP_ROWS, 0)
    ).astype(jnp.int32)
    return ClipDynamics(
        speed=v,
        speed_smooth=vs,
        minima_t=minima.t,
        minima_mask=minima.mask,
        candidates=cand.frames,
        candidate_mask=cand.mask,
        weights=cand.weights,
        used_uniform=cand.used_uniform,
        interpolated=traj.interpolated,
        status=status,
    )


def batched_dynamics(
    wrist: Float[Array, "B T D"],
    valid: Bool[Array, "B T"],
    length: Int[Array, " B"],
    *,
    fps: float,
    window: int | None = None,
    polyorder: int = 2,
    mode: str = "interp",
    bc_type: str = "natural",
    n_ac: int = 5,
    max_minima: int = 32,
    min_prominence: float = 0.1,
    min_separation: float | None = None,
    n_adj: int = 2,
    lam: float = DEFAULT_LAMBDA,
    gap_min_s: float | None = 1.0,
) -> ClipDynamics:
    """`clip_dynamics` over a batch of clips in one length bucket (one fps a batch).

    Jit it at the call site with every keyword static, e.g.
    ``jax.jit(functools.partial(batched_dynamics, fps=30.0))``.
    """
    kw = dict(
        fps=fps,
        window=window,
        polyorder=polyorder,
        mode=mode,
        bc_type=bc_type,
        n_ac=n_ac,
        max_minima=max_minima,
        min_prominence=min_prominence,
        min_separation=min_separation,
        n_adj=n_adj,
        lam=lam,
        gap_min_s=gap_min_s,
    )
    return jax.vmap(lambda w, m, n: clip_dynamics(w, m, n, **kw))(wrist, valid, length)
