"""Time the speed stage (Savitzky-Golay, cubic spline, minima, anchor weights) in JAX vs SciPy.

The JAX side is the jitted, vmapped kernel chain over one padded bucket of clips. The SciPy side is
the per-clip loop a user would otherwise write: ``savgol_filter`` + ``CubicSpline`` + the roots
of its derivative (kept where the second derivative is positive, strictly inside the clip) + the
N_ac nearest frames and their softmax weights. Both see the same speed curves (from synthetic
minimum-jerk reach/carry motion with depth-like jitter) and the same settings, with the
prominence and separation filters off so minimum counts can be compared one to one.

Compile time is reported apart; steady state is the median of ``--repeats`` runs after a
warm-up, each ending in ``block_until_ready``. Absolute times on a shared machine are noisy:
quote the ratio.

    .venv/bin/python benchmarks/bench_speed_stage.py [--clips 1024] [--length 300] [--fps 30]
"""

from __future__ import annotations

import argparse
import statistics
import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from egoloc_jax.kernels.dynamics import default_window
from egoloc_jax.kernels.minima import spline_minima
from egoloc_jax.kernels.sampling import anchor_candidates
from egoloc_jax.kernels.savgol import savgol_filter
from egoloc_jax.kernels.spline import cubic_spline
from scipy.interpolate import CubicSpline
from scipy.signal import savgol_filter as scipy_savgol


def synthetic_speeds(n_clips: int, length: int, fps: float, seed: int = 0) -> np.ndarray:
    """Wrist speed curves [n_clips, length] (m/s) of random minimum-jerk moves with jitter."""
    rng = np.random.default_rng(seed)
    out = np.empty((n_clips, length))
    for b in range(n_clips):
        pts, p = [], rng.uniform(-0.2, 0.2, 3)
        while sum(len(s) for s in pts) < length + 1:
            n = int(rng.uniform(0.5, 1.5) * fps)
            q = p + rng.normal(0, 0.15, 3)
            tau = np.linspace(0, 1, n, endpoint=False)[:, None]
            pts.append(p + (q - p) * (10 * tau**3 - 15 * tau**4 + 6 * tau**5))
            p = q
        x = np.concatenate(pts)[: length + 1] + rng.normal(0, 0.001, (length + 1, 3))
        out[b] = np.linalg.norm(np.diff(x, axis=0), axis=1) * fps
    return out


def jax_stage(v, length, *, window, polyorder, max_minima, n_ac, min_prominence, min_separation):
    """The kernel chain for one clip (vmapped and jitted below)."""
    vs = savgol_filter(v, length, window=window, polyorder=polyorder)
    knots = jnp.arange(v.shape[0], dtype=v.dtype)
    sp = cubic_spline(knots, vs, length, bc_type="natural")
    mins = spline_minima(
        sp, max_minima=max_minima, min_prominence=min_prominence, min_separation=min_separation
    )
    cand = anchor_candidates(mins.t, mins.mask, vs, length, n_ac=n_ac)
    return mins.mask.sum(), cand.frames, cand.weights, mins.overflow


def scipy_stage(v: np.ndarray, window: int, polyorder: int, n_ac: int, lam: float = 5.0):
    """The per-clip SciPy loop body."""
    vs = scipy_savgol(v, window, polyorder)
    t = np.arange(len(v), dtype=np.float64)
    cs = CubicSpline(t, vs, bc_type="natural")
    roots = cs.derivative().roots(extrapolate=False)
    roots = roots[(roots > t[0]) & (roots < t[-1])]
    mins = roots[cs(roots, 2) > 0]
    scale = np.median(np.abs(vs)) or 1.0
    frames, weights = [], []
    for m in mins:
        start = int(np.clip(np.floor(m - (n_ac - 1) / 2 + 0.5), 0, len(v) - n_ac))
        f = np.arange(start, start + n_ac)
        e = np.exp(-lam * (vs[f] - vs[f].min()) / scale)
        frames.append(f)
        weights.append(e / e.sum())
    return len(mins), frames, weights


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=int, default=1024)
    ap.add_argument("--length", type=int, default=300)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scipy-clips", type=int, default=256, help="clips timed in the SciPy loop")
    ap.add_argument("--max-minima", type=int, default=64, help="static minima slots a clip")
    args = ap.parse_args()

    window = default_window(args.fps)
    polyorder, n_ac, max_minima = 2, 5, args.max_minima
    v_np = synthetic_speeds(args.clips, args.length, args.fps)
    v = jnp.asarray(v_np, jnp.float32)
    lengths = jnp.full((args.clips,), args.length, jnp.int32)

    results = {}
    for name, prom, sep in [("filters off", 0.0, 0.0), ("default filters", 0.1, 0.25 * args.fps)]:
        fn = jax.jit(
            jax.vmap(
                partial(
                    jax_stage,
                    window=window,
                    polyorder=polyorder,
                    max_minima=max_minima,
                    n_ac=n_ac,
                    min_prominence=prom,
                    min_separation=sep,
                )
            )
        )
        t0 = time.perf_counter()
        compiled = fn.lower(v, lengths).compile()
        compile_s = time.perf_counter() - t0
        jax.block_until_ready(compiled(v, lengths))  # warm-up
        runs = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            out = jax.block_until_ready(compiled(v, lengths))
            runs.append(time.perf_counter() - t0)
        results[name] = (compile_s, statistics.median(runs), out)

    n_sc = min(args.scipy_clips, args.clips)
    runs = []
    for _ in range(max(1, args.repeats // 2)):
        t0 = time.perf_counter()
        sc = [scipy_stage(v_np[b], window, polyorder, n_ac) for b in range(n_sc)]
        runs.append((time.perf_counter() - t0) / n_sc)
    scipy_per_clip = statistics.median(runs)

    jax_counts = np.asarray(results["filters off"][2][0])[:n_sc]
    sc_counts = np.asarray([c for c, _, _ in sc])
    agree = float(np.mean(jax_counts == sc_counts))
    overflow = int(np.asarray(results["filters off"][2][3]).sum())
    print(
        f"device: {jax.devices()[0].platform}; clips {args.clips} x {args.length} samples "
        f"at {args.fps:g} fps; savgol window {window}, order {polyorder}; natural spline"
    )
    for name, (compile_s, steady, _) in results.items():
        per_clip = steady / args.clips
        print(
            f"JAX ({name}): compile {compile_s:.2f} s; steady {steady * 1e3:.2f} ms a batch, "
            f"{per_clip * 1e6:.1f} us a clip, {1 / per_clip:,.0f} clips/s"
        )
    print(
        f"SciPy loop ({n_sc} clips): {scipy_per_clip * 1e6:.1f} us a clip, "
        f"{1 / scipy_per_clip:,.0f} clips/s"
    )
    ratio = scipy_per_clip / (results["filters off"][1] / args.clips)
    print(f"throughput ratio JAX/SciPy (filters off): {ratio:.1f}x")
    print(
        f"minimum counts equal to SciPy's: {agree * 100:.1f}% of {n_sc} clips "
        f"(mean {sc_counts.mean():.2f}, max {sc_counts.max()} minima a clip; "
        f"{overflow} JAX clips overflowed {max_minima} slots)"
    )


if __name__ == "__main__":
    main()
