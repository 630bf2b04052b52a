"""Depth decode throughput: PNG (one thread, thread pool) against the packed memory map.

    python -m benchmarks.bench_decode [CORPUS] [--frames N] [--repeats R] [--pack]

Without CORPUS it writes a temporary corpus with realistic depth (smooth surfaces, noise growing
with distance, holes at edges, 640x480 and 424x240) through write_clip, packs it, and times, per
resolution, in frames per second of float32 metres [H, W]:

- PNG, one thread: decode each uint16 PNG and convert to metres, in a loop;
- PNG, thread pool: the same through ClipReader.depth_stack (the shared decode pool);
- packed, one thread: read_depth from the memory map, frame by frame;
- packed, thread pool: depth_stack from the memory map (every pixel converted to metres), into
  a new array, and into a reused `out=` buffer (no page faults of a fresh allocation);
- floor: reading an in-memory float32 frame once (a sum over it), the bandwidth bound.

Files are in the page cache (a warm-up pass runs first): this measures decode, not the disk.
With CORPUS, its clips with depth are used; packed figures need a fresh pack (`egoloc pack`, or
--pack to pack it here). Figures are medians of R runs; quote the ratios, not the absolute times.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from egoloc_jax.io import Clip, ClipMeta, ClipReader, Intrinsics, iter_corpus, pack_clip, write_clip
from egoloc_jax.io.video import decode_pool

__all__ = ["main", "realistic_depth"]

SIZES = ((640, 480), (424, 240))


def realistic_depth(num_frames: int, width: int, height: int, *, seed: int = 0) -> np.ndarray:
    """Depth in metres [T, H, W] of a desk scene seen by a moving head camera, D435i-like.

    A table plane rising towards the bottom of the image, a back wall, two boxes, noise whose
    sigma grows with the square of the distance, holes at depth edges and beyond 4 m.
    """
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:height, 0:width].astype(np.float32)
    out = np.empty((num_frames, height, width), np.float32)
    for t in range(num_frames):
        du, dv = 8 * np.sin(t / 15), 5 * np.cos(t / 20)  # head motion, in pixels
        uu, vv = (u + du) / width, (v + dv) / height
        wall = np.full_like(uu, 2.6) + 0.3 * uu
        table = np.where(vv > 0.45, 0.55 + 1.6 * (1.0 - vv), np.inf)
        z = np.minimum(wall, table)
        for cu, cv, half, depth in ((0.35, 0.6, 0.08, 0.8), (0.65, 0.55, 0.06, 1.0)):
            box = (np.abs(uu - cu) < half) & (np.abs(vv - cv) < half * 1.3)
            z = np.where(box, np.minimum(z, depth + 0.05 * (uu - cu)), z)
        z = z + rng.normal(0.0, 1.0, z.shape).astype(np.float32) * 0.0014 * z * z
        edges = np.abs(np.diff(z, axis=1, prepend=z[:, :1])) > 0.05
        z[edges | (z > 4.0) | (rng.random(z.shape) < 0.02)] = 0.0
        out[t] = z
    return out


def write_corpus(root: Path, frames: int) -> list[Path]:
    paths = []
    for width, height in SIZES:
        meta = ClipMeta(
            fps=30.0,
            width=width,
            height=height,
            num_frames=frames,
            intrinsics=Intrinsics(0.9 * width, 0.9 * width, (width - 1) / 2, (height - 1) / 2),
        )
        rgb = np.zeros((frames, height, width, 3), np.uint8)
        clip = Clip(f"desk_{width}x{height}", meta, rgb, realistic_depth(frames, width, height))
        paths.append(write_clip(clip, root / clip.name))
    return paths


def median_fps(fn: Callable[[], object], frames: int, repeats: int) -> tuple[float, float]:
    """(median, best) frames per second over `repeats` timed runs after one warm-up.

    The best run is printed beside the median because on a shared, loaded machine the median
    mostly measures the other tenants.
    """
    fn()  # warm-up: page cache, pool threads, allocator
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return frames / statistics.median(times), frames / min(times)


def bench_clip(
    png: ClipReader, packed: ClipReader | None, frames: int, repeats: int
) -> dict[str, tuple[float, float]]:
    n = min(frames, png.num_frames)
    idx = list(range(n))
    unit = np.float32(png.meta.depth_unit_m)

    def png_single() -> None:
        for t in idx:
            np.multiply(png.depth_png_raw(t), unit, dtype=np.float32)

    results = {
        "PNG, one thread": median_fps(png_single, n, repeats),
        "PNG, thread pool": median_fps(lambda: png.depth_stack(idx), n, repeats),
    }
    if packed is not None:

        def packed_single() -> None:
            for t in idx:
                packed.read_depth(t)

        results["packed, one thread"] = median_fps(packed_single, n, repeats)
        results["packed, thread pool"] = median_fps(lambda: packed.depth_stack(idx), n, repeats)
        buffer = np.empty((n, png.meta.height, png.meta.width), np.float32)
        results["packed, pool, reused out"] = median_fps(
            lambda: packed.depth_stack(idx, out=buffer), n, repeats
        )
    stack = png.depth_stack(idx)

    def floor() -> None:
        for t in idx:
            stack[t].sum()

    results["floor: read float32 once"] = median_fps(floor, n, repeats)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("corpus", nargs="?", type=Path, help="a corpus (default: a temporary one)")
    parser.add_argument("--frames", type=int, default=60, help="frames per clip (default: 60)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs (default: 5)")
    parser.add_argument("--pack", action="store_true", help="pack CORPUS first if needed")
    parser.add_argument("--clips", type=int, default=4, help="clips of CORPUS to time (default: 4)")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="egoloc-bench-") as tmp:
        if args.corpus is None:
            start = time.perf_counter()
            paths = write_corpus(Path(tmp), args.frames)
            print(
                f"wrote {len(paths)} clips of {args.frames} frames in {time.perf_counter() - start:.1f} s"
            )
            corpus, do_pack = Path(tmp), True
        else:
            corpus, do_pack = args.corpus, args.pack
        readers = [
            e.reader for e in iter_corpus(corpus) if e.reader is not None and e.reader.has_depth
        ]
        if not readers:
            print(f"no readable clips with depth in {corpus}", file=sys.stderr)
            return 1
        readers = readers[: args.clips]
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(
            f"{os.cpu_count()} CPUs (load average {load:.1f}), decode pool of {decode_pool()._max_workers} threads, "
            f"{args.frames} frames per clip, median of {args.repeats}"
        )
        for reader in readers:
            if do_pack:
                start = time.perf_counter()
                status, _ = pack_clip(reader)
                print(f"pack {reader.name}: {status} in {time.perf_counter() - start:.2f} s")
            from egoloc_jax.io import open_clip

            png = open_clip(reader.path, use_packed=False)
            packed = open_clip(reader.path)
            if packed.depth_source != "packed":
                packed = None
            res = bench_clip(png, packed, args.frames, args.repeats)
            m = png.meta
            print(f"\n{reader.name}: {m.width}x{m.height}, {min(args.frames, m.num_frames)} frames")
            print(f"  {'':26s} {'median':>10s} {'best':>10s}  (frames/s)  median ms/frame")
            for label, (fps, best_fps) in res.items():
                print(f"  {label:26s} {fps:10.0f} {best_fps:10.0f}  {1000 / fps:20.3f}")
            res = {k: v[0] for k, v in res.items()}  # ratios of medians
            base = res["PNG, one thread"]
            print(f"  ratio PNG pool / PNG one thread:       {res['PNG, thread pool'] / base:6.2f}")
            if packed is not None:
                best = res["packed, thread pool"]
                print(f"  ratio packed pool / PNG one thread:    {best / base:6.1f}")
                print(
                    f"  ratio packed pool / PNG pool:          {best / res['PNG, thread pool']:6.1f}"
                )
                print(
                    f"  ratio packed one thread / PNG one:     {res['packed, one thread'] / base:6.1f}"
                )
                print(
                    f"  ratio floor / packed pool:             {res['floor: read float32 once'] / best:6.2f}"
                )
            else:
                print("  (no fresh pack: run `egoloc pack` or pass --pack for packed figures)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
