"""Camera egomotion: our jitted JAX ICP against Open3D, side by side, with drift against the truth.

For each depth sequence (rendered by tests/_depth_scenes.py at each --size, or the clips of a
synthetic corpus folder with gt/poses.npy), it times:

- ours, frame to frame: `icp_batch` over batches of consecutive pairs (compile apart, warm-up,
  block_until_ready, median of --repeats);
- ours, the egomotion stage: `egomotion_batch` (frame-to-keyframe scan) over --clips copies;
- Open3D legacy point-to-plane ICP on every 4th pixel (KD-tree normals), per pair;
- Open3D tensor RGB-D odometry, point-to-plane, per pair;

and prints ms per pair, Open3D's time over ours, and the final and worst drift of each chain.

    .venv/bin/python benchmarks/bench_icp.py                    # 424x240 and 640x480, 150 frames
    .venv/bin/python benchmarks/bench_icp.py --corpus out/synth --max-clips 2
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the analytic scenes and the Open3D reference live there


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _drift(est: np.ndarray, true: np.ndarray) -> tuple[float, float, float]:
    from _depth_scenes import pose_errors

    te, re = pose_errors(np.asarray(est, np.float64), true)
    return float(te[-1]), float(re[-1]), float(te.max())


def _load_corpus(
    folder: Path, max_clips: int
) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    import cv2

    out = []
    for clip in sorted(p for p in folder.iterdir() if (p / "gt" / "poses.npy").exists()):
        meta = json.loads((clip / "meta.json").read_text())
        unit = float(meta.get("depth_unit_m") or 0.001)
        files = sorted((clip / "depth").glob("*.png"))
        depth = np.stack(
            [cv2.imread(str(f), cv2.IMREAD_UNCHANGED).astype(np.float32) * unit for f in files]
        )
        k = meta["intrinsics"]
        intr = np.array([k["fx"], k["fy"], k["cx"], k["cy"]], np.float64)
        out.append((clip.name, depth, np.load(clip / "gt" / "poses.npy"), intr))
        if len(out) >= max_clips:
            break
    return out


def bench_sequence(
    name: str,
    depth: np.ndarray,
    true: np.ndarray,
    intr: np.ndarray,
    *,
    batch: int,
    clips: int,
    repeats: int,
    open3d_pairs: int,
) -> dict[str, dict[str, float]]:
    import jax
    import jax.numpy as jnp
    from _open3d_ref import LegacyIcp, TensorOdometry, chain
    from egoloc_jax.kernels.egomotion import EgomotionConfig, egomotion_batch
    from egoloc_jax.kernels.icp import IcpConfig, icp_batch

    n, h, w = depth.shape
    pairs = n - 1
    rows: dict[str, dict[str, float]] = {}

    # Ours, frame to frame, in batches of pairs (the last batch padded and masked).
    cfg = IcpConfig()
    f = jax.jit(icp_batch, static_argnames="config")
    nb = -(-pairs // batch)
    src = np.zeros((nb * batch, h, w), np.float32)
    tgt = np.zeros_like(src)
    src[:pairs], tgt[:pairs] = depth[1:], depth[:-1]
    mask = np.arange(nb * batch) < pairs
    src_j = jnp.asarray(src).reshape(nb, batch, h, w)
    tgt_j = jnp.asarray(tgt).reshape(nb, batch, h, w)
    mask_j = jnp.asarray(mask).reshape(nb, batch)
    kk = jnp.broadcast_to(jnp.asarray(intr, jnp.float32), (batch, 4))

    def run_pairs():
        outs = [f(src_j[i], tgt_j[i], kk, mask_j[i], config=cfg)[0] for i in range(nb)]
        return jax.block_until_ready(outs)

    t0 = time.perf_counter()
    jax.block_until_ready(f(src_j[0], tgt_j[0], kk, mask_j[0], config=cfg))
    compile_s = time.perf_counter() - t0
    rel = np.concatenate([np.asarray(r) for r in run_pairs()])[:pairs]
    sec = _median_time(run_pairs, repeats)
    ft, fr, fm = _drift(chain(rel.astype(np.float64)), true)
    rows["ours f2f (icp_batch)"] = dict(
        ms=1e3 * sec / pairs, compile_s=compile_s, final_m=ft, final_deg=fr, max_m=fm
    )

    # Ours, the egomotion stage: frame-to-keyframe scan, vmapped over `clips` clips.
    ecfg = EgomotionConfig()
    g = jax.jit(egomotion_batch, static_argnames="config")
    d_b = jnp.asarray(np.broadcast_to(depth, (clips, n, h, w)))
    k_b = jnp.broadcast_to(jnp.asarray(intr, jnp.float32), (clips, 4))
    len_b = jnp.full((clips,), n, jnp.int32)
    ex_b = jnp.zeros(d_b.shape, bool)
    t0 = time.perf_counter()
    res = jax.block_until_ready(g(d_b, k_b, len_b, ex_b, config=ecfg))
    compile_s = time.perf_counter() - t0
    sec = _median_time(
        lambda: jax.block_until_ready(g(d_b, k_b, len_b, ex_b, config=ecfg)), repeats
    )
    ft, fr, fm = _drift(np.asarray(res.poses[0]), true)
    rows["ours egomotion (keyframes)"] = dict(
        ms=1e3 * sec / (clips * pairs), compile_s=compile_s, final_m=ft, final_deg=fr, max_m=fm
    )

    # Open3D, per pair, as a user's loop would call it (clouds and images built inside the loop).
    m = min(pairs, open3d_pairs)
    for label, method in (
        ("open3d legacy p2plane icp, stride 4", LegacyIcp(intr, stride=4)),
        ("open3d tensor rgbd odometry p2plane", TensorOdometry(intr)),
    ):
        t0 = time.perf_counter()
        rel_o = np.stack([method.pair(depth[i + 1], depth[i]) for i in range(m)])
        sec = time.perf_counter() - t0
        ft, fr, fm = _drift(chain(rel_o), true[: m + 1])
        rows[label] = dict(ms=1e3 * sec / m, compile_s=0.0, final_m=ft, final_deg=fr, max_m=fm)
        if m < pairs:
            rows[label]["note_pairs"] = m

    base = rows["ours f2f (icp_batch)"]["ms"]
    print(f"\n== {name}: {n} frames, {w}x{h}, batch {batch}, {clips} clips for the stage ==")
    print(
        f"{'method':40s} {'ms/pair':>9s} {'x ours':>8s} {'compile s':>9s} {'final mm':>9s} {'final deg':>9s} {'max mm':>8s}"
    )
    for label, r in rows.items():
        extra = f"  (first {int(r['note_pairs'])} pairs)" if "note_pairs" in r else ""
        print(
            f"{label:40s} {r['ms']:9.2f} {r['ms'] / base:8.1f} {r['compile_s']:9.1f} "
            f"{1e3 * r['final_m']:9.1f} {r['final_deg']:9.3f} {1e3 * r['max_m']:8.1f}{extra}"
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", nargs="+", default=["424x240", "640x480"], help="WxH to render")
    parser.add_argument("--frames", type=int, default=150, help="frames per rendered sequence")
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--corpus", type=Path, default=None, help="synthetic corpus folder instead")
    parser.add_argument("--max-clips", type=int, default=2)
    parser.add_argument("--batch", type=int, default=8, help="pairs per icp_batch call")
    parser.add_argument("--clips", type=int, default=4, help="clips per egomotion_batch call")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--open3d-pairs", type=int, default=10**9, help="cap Open3D's pairs (time)")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()

    import jax

    print(f"jax {jax.__version__} on {jax.devices()[0].platform}")
    sequences = []
    if args.corpus is not None:
        sequences = _load_corpus(args.corpus, args.max_clips)
        if not sequences:
            raise SystemExit(f"{args.corpus}: no clip folder with gt/poses.npy")
    else:
        from _depth_scenes import Noise, render_sequence

        for size in args.size:
            w, h = (int(x) for x in size.lower().split("x"))
            t0 = time.perf_counter()
            depth, true, intr = render_sequence(
                args.frames, w, h, fps=args.fps, seed=0, noise=Noise()
            )
            print(f"rendered {size} in {time.perf_counter() - t0:.1f} s")
            sequences.append((f"analytic room {size}", depth, true, intr))
    results = {}
    for name, depth, true, intr in sequences:
        results[name] = bench_sequence(
            name,
            depth,
            true,
            intr,
            batch=args.batch,
            clips=args.clips,
            repeats=args.repeats,
            open3d_pairs=args.open3d_pairs,
        )
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
