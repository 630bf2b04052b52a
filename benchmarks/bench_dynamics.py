"""The whole motion stage against the per-clip loop a user would otherwise write, side by side.

Ours: `egoloc_jax.motion.run_motion` (hand masks, frame-to-keyframe point-to-plane ICP, robust
wrist back-projection, global trajectory, Savitzky-Golay, spline minima, anchor candidates), batched
and jitted. Theirs: per clip, Open3D's legacy point-to-plane ICP frame to frame (KD-tree normals,
every 4th pixel), the wrist's depth as a window median, then scipy's savgol_filter, CubicSpline
and its derivative's roots. Both read the same packed depth and are scored against the same
ground truth (drift, anchor recall). Compile time is reported apart; steady state is the median of
the repeats after it. Also printed: the floor of reading the packed depth once.

    python -m benchmarks.bench_dynamics [--corpus DIR] [--clips 16] [--baseline-clips 4]
        [--limit N] [--icp-levels "8,3,0.10;4,3,0.03"]

--limit uses the corpus's first N clips; --icp-levels replaces the registration's levels
(stride, iterations, rejection distance in metres, coarse to fine) to weigh speed against drift;
--baseline-clips 0 skips the Open3D loop.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import savgol_filter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the Open3D reference lives beside the tests

from egoloc_jax.kernels.dynamics import default_window  # noqa: E402

from egoloc_jax.cli._motion_args import parse_icp_levels  # noqa: E402
from egoloc_jax.io.corpus import iter_corpus  # noqa: E402
from egoloc_jax.io.pack import pack_clip  # noqa: E402
from egoloc_jax.motion.record import ClipMotion  # noqa: E402
from egoloc_jax.motion.report import clip_accuracy, summarize_accuracy  # noqa: E402
from egoloc_jax.motion.stage import MotionOptions, StageTimings, run_motion  # noqa: E402


def make_corpus(out: Path, clips: int, preset: str) -> Path:
    from egoloc_jax.synth import write_corpus

    write_corpus(out, preset=preset, clips=clips, seed=11, progress=False)
    return out


def read_floor(corpus: Path, limit: int | None = None) -> tuple[float, int]:
    """Seconds to read every clip's packed depth once into float32 metres, and the frame count."""
    frames = 0
    start = time.perf_counter()
    for entry in clip_entries(corpus, limit):
        depth = entry.reader.depth_stack()
        frames += depth.shape[0]
    return time.perf_counter() - start, frames


def parse_levels(spec: str) -> tuple[tuple[int, int, float], ...]:
    try:
        return parse_icp_levels(spec)
    except ValueError as exc:
        raise SystemExit(str(exc)) from exc


def motion_options(levels: tuple[tuple[int, int, float], ...] | None) -> MotionOptions:
    options = MotionOptions()
    if levels is None:
        return options
    icp = dataclasses.replace(options.egomotion.icp, levels=levels)
    return dataclasses.replace(options, egomotion=dataclasses.replace(options.egomotion, icp=icp))


def clip_entries(corpus: Path, limit: int | None) -> list:
    return list(itertools.islice(iter_corpus(corpus), limit))


def ours(corpus: Path, repeats: int, options: MotionOptions, limit: int | None = None) -> dict:
    runs = []
    compile_s = None
    records = []
    for _ in range(repeats + 1):
        timings = StageTimings()
        start = time.perf_counter()
        records = list(run_motion(clip_entries(corpus, limit), options, timings=timings))
        wall = time.perf_counter() - start
        if compile_s is None:
            compile_s = timings.compile_s
        else:
            runs.append(wall)
    wall = statistics.median(runs)
    return {"wall_s": wall, "compile_s": compile_s, "clips": len(records), "records": records,
            "frames": sum(r.num_frames for r in records)}  # fmt: skip


def wrist_depth(depth: np.ndarray, u: float, v: float, half: int = 4) -> float:
    r, c = round(v), round(u)
    patch = depth[max(0, r - half) : r + half + 1, max(0, c - half) : c + half + 1]
    good = patch[patch > 0]
    return float(np.median(good)) if good.size else 0.0


def baseline_clip(reader, icp) -> ClipMotion:
    from _open3d_ref import chain

    depth = reader.depth_stack()
    k = reader.meta.intrinsics
    hands = reader.hands()
    n = reader.num_frames
    clouds = [icp.cloud(d) for d in depth]
    rel = [icp.register(clouds[t], clouds[t - 1]) for t in range(1, n)]
    poses = chain(np.array(rel)) if rel else np.eye(4)[None]
    cam = np.zeros((n, 3))
    for t, h in enumerate(hands):
        if h.wrist is None:
            continue
        z = wrist_depth(depth[t], *h.wrist)
        cam[t] = [(h.wrist[0] - k.cx) / k.fx * z, (h.wrist[1] - k.cy) / k.fy * z, z]
    glob = np.einsum("tij,tj->ti", poses[:, :3, :3], cam) + poses[:, :3, 3]
    speed = np.linalg.norm(np.diff(glob, axis=0), axis=1) * reader.meta.fps
    speed = np.append(speed, speed[-1])
    window = min(default_window(reader.meta.fps), n - (1 - n % 2))
    smooth = savgol_filter(speed, window, 2)
    spline = CubicSpline(np.arange(n), smooth, bc_type="natural")
    roots = spline.derivative().roots(extrapolate=False)
    minima = np.array([r for r in roots if 0 < r < n - 1 and spline(r, 2) > 0])
    cands = np.array(
        [np.clip(np.round(m) + np.arange(-2, 3), 0, n - 1) for m in minima], int
    ).reshape(-1, 5)
    weights = (
        np.exp(-5 * smooth[cands] / max(np.median(smooth), 1e-9))
        if cands.size
        else np.zeros((0, 5))
    )
    weights = weights / np.maximum(weights.sum(axis=1, keepdims=True), 1e-12)
    return ClipMotion(
        name=reader.name, mode="3d", status="ok", error=None, fps=reader.meta.fps, num_frames=n,
        wrist_uv=np.zeros((n, 2)), wrist_cam=cam, wrist_global=glob,
        wrist_interpolated=np.zeros(n, bool), poses=poses, speed=speed, speed_smooth=smooth,
        minima=minima, candidates=cands, weights=weights, used_uniform=False,
    )  # fmt: skip


def theirs(corpus: Path, clips: int) -> dict:
    if clips <= 0:
        return {"wall_s": float("nan"), "clips": 0, "records": [], "frames": 0}
    from _open3d_ref import LegacyIcp

    records = []
    start = time.perf_counter()
    for entry in clip_entries(corpus, clips):
        k = entry.reader.meta.intrinsics
        icp = LegacyIcp(np.array([k.fx, k.fy, k.cx, k.cy]))
        records.append(baseline_clip(entry.reader, icp))
    wall = time.perf_counter() - start
    return {"wall_s": wall, "clips": len(records), "records": records,
            "frames": sum(r.num_frames for r in records)}  # fmt: skip


def accuracy(corpus: Path, records: list[ClipMotion]) -> dict:
    per_clip = {r.name: clip_accuracy(r, corpus / r.name) for r in records}
    return summarize_accuracy({k: v for k, v in per_clip.items() if v is not None})


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--corpus", type=Path, default=None, help="a synthetic corpus (default: build one)"
    )
    parser.add_argument(
        "--clips", type=int, default=16, help="clips to build when no corpus is given"
    )
    parser.add_argument("--preset", default="desktil", choices=["desktil", "manitil"])
    parser.add_argument(
        "--baseline-clips", type=int, default=4, help="clips the Open3D loop runs (it is slow)"
    )
    parser.add_argument(
        "--repeats", type=int, default=2, help="timed repeats of ours after the compiling one"
    )
    parser.add_argument("--limit", type=int, default=None, help="use the corpus's first N clips")
    parser.add_argument("--icp-levels", default=None, help="registration levels, coarse to fine")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = parser.parse_args()
    options = motion_options(parse_levels(args.icp_levels) if args.icp_levels else None)
    with tempfile.TemporaryDirectory() as tmp:
        corpus = args.corpus or make_corpus(Path(tmp) / "corpus", args.clips, args.preset)
        # Only the clips it times: packing and the floor cover the same --limit.
        for entry in clip_entries(corpus, args.limit):
            pack_clip(entry.reader)
        floor_s, floor_frames = read_floor(corpus, args.limit)
        a = ours(corpus, args.repeats, options, args.limit)
        b = theirs(corpus, args.baseline_clips)
        # Side by side on the clips both ran; on all of ours when the loop is skipped.
        acc_a = accuracy(corpus, a["records"][: args.baseline_clips or None])
        acc_b = accuracy(corpus, b["records"])
        acc_all = accuracy(corpus, a["records"])
    ours_cps = a["clips"] / a["wall_s"]
    theirs_cps = b["clips"] / b["wall_s"] if b["clips"] else float("nan")
    result = {
        "clips": a["clips"],
        "frames": a["frames"],
        "ours": {"clips_per_s": ours_cps, "frames_per_s": a["frames"] / a["wall_s"], "compile_s": a["compile_s"],
                 "accuracy_same_clips": acc_a, "accuracy_all_clips": acc_all},
        "icp_levels": [list(level) for level in options.egomotion.icp.levels],
        "open3d_scipy_loop": {"clips_per_s": theirs_cps, "frames_per_s": b["frames"] / b["wall_s"] if b["clips"] else float("nan"),
                              "clips": b["clips"], "accuracy": acc_b},
        "speedup": ours_cps / theirs_cps,
        "read_floor_frames_per_s": floor_frames / floor_s,
        "ours_vs_floor": (floor_frames / floor_s) / (a["frames"] / a["wall_s"]),
    }  # fmt: skip
    print(f"corpus: {a['clips']} clips, {a['frames']} frames")
    print(f"{'':28}{'clips/s':>10}{'frames/s':>10}{'drift mm (median)':>20}{'recall@5':>10}")
    for name, cps, fps, acc in (
        ("EgoLoc-JAX motion stage", ours_cps, a["frames"] / a["wall_s"], acc_a),
        ("Open3D ICP + scipy loop", theirs_cps, result["open3d_scipy_loop"]["frames_per_s"], acc_b),
    ):
        if name.startswith("Open3D") and not b["clips"]:
            continue
        drift = (acc.get("drift_mm") or {}).get("median", float("nan"))
        print(
            f"{name:28}{cps:10.2f}{fps:10.1f}{drift:20.1f}{acc.get('recall@5') or float('nan'):10.3f}"
        )
    if b["clips"]:
        print(
            f"speed-up: {result['speedup']:.1f}x (compile {a['compile_s']:.1f} s apart, once per shape)"
        )
    else:
        print(f"Open3D loop skipped (compile {a['compile_s']:.1f} s apart, once per shape)")
    print(f"reading the packed depth once: {result['read_floor_frames_per_s']:.0f} frames/s; "
          f"ours is {result['ours_vs_floor']:.0f}x below that floor")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(result, indent=1, default=float))


if __name__ == "__main__":
    main()
