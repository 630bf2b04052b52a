"""Corpora: many clips in parallel over processes, identical bytes whatever the worker count."""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

__all__ = ["write_corpus"]


def _one(job: tuple) -> str:
    out, preset, index, seed, clutter, size, hand_noise_px, motion_blur = job
    from egoloc_jax.synth.clip import generate_clip, write_synthetic_clip

    clip, gt = generate_clip(
        preset,
        index,
        seed,
        clutter=clutter,
        size=size,
        hand_noise_px=hand_noise_px,
        motion_blur=motion_blur,
    )
    folder = Path(out) / clip.name
    write_synthetic_clip(clip, gt, folder)
    return str(folder)


def _init_worker() -> None:
    # One process per core already: OpenCV's own threads would only fight over the same cores.
    import cv2

    cv2.setNumThreads(1)


def write_corpus(
    out: str | os.PathLike[str],
    *,
    preset: str,
    clips: int,
    seed: int,
    clutter: str | None = None,
    size: tuple[int, int] = (424, 240),
    workers: int | None = None,
    progress: bool = True,
    hand_noise_px: float = 0.0,
    motion_blur: bool = False,
    start: int = 0,
) -> list[Path]:
    """Write clips `start .. start + clips - 1` as `{preset}_{index:05d}` folders under `out`.

    Each clip depends only on (seed, preset, index, options), so any shard of indices can be
    written anywhere and the union is the same corpus. A progress line goes to stderr.
    """
    from egoloc_jax.synth.plan import PRESETS

    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    if clips < 0:
        raise ValueError(f"clips must be >= 0, got {clips}")
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    jobs = [
        (str(root), preset, i, seed, clutter, tuple(size), hand_noise_px, motion_blur)
        for i in range(start, start + clips)
    ]
    workers = max(1, min(workers or os.cpu_count() or 1, max(len(jobs), 1)))
    t0 = time.perf_counter()
    done: list[Path] = []

    def report(n: int) -> None:
        if not progress:
            return
        dt = time.perf_counter() - t0
        rate = n / dt if dt > 0 else 0.0
        eta = (len(jobs) - n) / rate if rate > 0 else float("nan")
        end = "\n" if n == len(jobs) else ""
        print(
            f"\rsynth {preset}: {n}/{len(jobs)} clips, {rate:.2f} clips/s, {dt:.0f} s elapsed,"
            f" eta {eta:.0f} s  ",
            end=end,
            file=sys.stderr,
            flush=True,
        )

    if workers == 1:
        _init_worker()
        for job in jobs:
            done.append(Path(_one(job)))
            report(len(done))
    else:
        # spawn, not fork: the parent may hold the writer's thread pool, and forking a process
        # with threads can deadlock the child.
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            max_workers=workers, initializer=_init_worker, mp_context=ctx
        ) as pool:
            for folder in pool.map(_one, jobs, chunksize=1):
                done.append(Path(folder))
                report(len(done))
    return done
