"""Synthetic-world throughput: clips and frames per second, rendering and writing included.

    python -m benchmarks.bench_synth [--desktil N] [--workers 1 2] [--manitil] [--breakdown]

For each worker count it writes N desktil clips (default 40, 424x240) to a temporary folder with
write_corpus, and one manitil clip (10 to 40 s at 30 fps), and prints clips/s and frames/s.
--breakdown also times one desktil clip's stages in-process (plan, render, sensors, encode).
Worker start-up (spawn) is included, as a user running `egoloc synth` pays it. Absolute times on
a shared machine are noisy: the load average is printed alongside.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

__all__ = ["main"]


def _frames(folders: list[Path]) -> int:
    import json

    return sum(json.loads((f / "meta.json").read_text())["num_frames"] for f in folders)


def _corpus(preset: str, clips: int, workers: int, start: int = 0) -> tuple[float, int]:
    from egoloc_jax.synth import write_corpus

    tmp = Path(tempfile.mkdtemp(prefix="bench_synth_"))
    try:
        t0 = time.perf_counter()
        folders = write_corpus(
            tmp, preset=preset, clips=clips, seed=123, workers=workers, progress=False, start=start
        )
        dt = time.perf_counter() - t0
        return dt, _frames(folders)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _breakdown() -> None:
    import numpy as np

    from egoloc_jax.synth import clip_rng, generate_clip, write_synthetic_clip
    from egoloc_jax.synth.clip import SynthScene
    from egoloc_jax.synth.plan import make_plan
    from egoloc_jax.synth.sensor import NoiseBank, sense_depth, sense_rgb, shade

    generate_clip("desktil", 0, 1)  # warm-up
    t0 = time.perf_counter()
    plan = make_plan("desktil", clip_rng(1, "desktil", 0), clutter="low")
    t1 = time.perf_counter()
    scene = SynthScene(plan, (424, 240))
    bank = NoiseBank(np.random.default_rng(0), 424, 240)
    frames = []
    for t in range(plan.num_frames):
        frames.append(scene.render(t)[0])
    t2 = time.perf_counter()
    for f in frames:
        sense_rgb(shade(f, scene.albedo_lut, bank.vignette), bank)
        sense_depth(f.z, f.material == 5, bank)
    t3 = time.perf_counter()
    clip, gt = generate_clip("desktil", 0, 1)
    t4 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="bench_synth_"))
    try:
        write_synthetic_clip(clip, gt, tmp / clip.name)
        t5 = time.perf_counter()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    n = plan.num_frames
    print(f"breakdown, one desktil clip ({n} frames, 424x240), ms per frame:")
    print(
        f"  plan {1e3 * (t1 - t0) / n:.2f}  render {1e3 * (t2 - t1) / n:.2f}  "
        f"sensors+shading {1e3 * (t3 - t2) / n:.2f}  generate_clip total "
        f"{1e3 * (t4 - t3) / n:.2f}  write (JPEG, PNG, npz, json) {1e3 * (t5 - t4) / n:.2f}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--desktil", type=int, default=40, help="desktil clips per run")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--no-manitil", action="store_true", help="skip the manitil clip")
    parser.add_argument("--breakdown", action="store_true", help="per-stage times of one clip")
    args = parser.parse_args(argv)
    print(
        f"synthetic world benchmark (cores: {os.cpu_count()}, load average "
        f"{' '.join(f'{x:.1f}' for x in os.getloadavg())})"
    )
    if args.breakdown:
        _breakdown()
    for workers in args.workers:
        dt, frames = _corpus("desktil", args.desktil, workers)
        print(
            f"desktil x{args.desktil}, workers={workers}: {args.desktil / dt:.2f} clips/s, "
            f"{frames / dt:.1f} frames/s ({dt:.1f} s; 1,000 clips ~ {1000 / (args.desktil / dt) / 60:.1f} min)"
        )
        if not args.no_manitil:
            # `workers` manitil clips, so every worker has one
            dt, frames = _corpus("manitil", workers, workers)
            print(
                f"manitil x{workers}, workers={workers}: {workers / dt:.3f} clips/s, "
                f"{frames / dt:.1f} frames/s ({frames} frames in {dt:.1f} s)"
            )
    print(f"load average after: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
