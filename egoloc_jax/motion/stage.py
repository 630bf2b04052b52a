"""The motion stage over a corpus: hand motion extraction and hand dynamics, batched.

Clips are read in a background thread (the next batch decodes while the current one computes),
padded into length buckets, and pushed through one jitted function per (bucket, image size, fps,
mode): hand exclusion masks, camera egomotion by point-to-plane registration, robust wrist
back-projection, the global trajectory, then speed, smoothing, spline minima and anchor
candidates. A second batch in the same bucket reuses the compiled function.

A clip that cannot be read is yielded as a failed record with its reason; the stage goes on.
"""

from __future__ import annotations

import functools
import math
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from egoloc_jax.io.corpus import CorpusEntry
from egoloc_jax.kernels.backproject import backproject_clips
from egoloc_jax.kernels.dynamics import batched_dynamics, default_separation
from egoloc_jax.kernels.egomotion import EgomotionConfig, egomotion_batch
from egoloc_jax.kernels.hand_mask import batched_hand_exclusion
from egoloc_jax.kernels.trajectory import batched_global_trajectory, fill_gaps
from egoloc_jax.motion.buckets import DEFAULT_BUCKETS, bucket_for
from egoloc_jax.motion.inputs import MotionInputs, load_inputs, stack_inputs
from egoloc_jax.motion.record import ClipMotion

__all__ = ["MotionOptions", "StageTimings", "minima_slots", "run_motion"]


def minima_slots(bucket: int, fps: float, floor: int = 32) -> int:
    """Minima slots for a length bucket: the most minima its frames can hold.

    Minima closer than the dynamics' minimum separation are merged, so a clip of `bucket` frames
    has at most bucket / separation + 1 of them. Static per (bucket, fps), so it adds no compile.
    """
    return max(floor, math.ceil(bucket / default_separation(fps)) + 1)


@dataclass(frozen=True)
class MotionOptions:
    """Options of the motion stage (defaults: the paper's N_ac = 5 and N_adj = 2).

    frame_budget: padded frames per batch; bounds the memory of a batch (depth is float32).
    force_2d: run the image-plane dynamics (SASS-2D) even on clips with depth.
    egomotion_2d: camera motion in the 2D mode (egoloc_jax.motion.egomotion2d): "homography" maps
    each frame's wrist into frame 0's image plane before the speed, "none" leaves it, "auto"
    (default) is homography on clips without depth and none on clips with depth run in 2D.
    max_minima: speed minima kept per clip; None (default) sizes it per length bucket so that no
    clip can overflow (`minima_slots`). A fixed cap keeps the earliest minima only: 32 cut off
    the second half of many 30 fps clips of half a minute.
    gap_min_s: a stretch of at least this many seconds whose wrist was not observed (the hand out
    of view) gets uniform anchor pools of its own (egoloc_jax.kernels.sampling.gap_rows; not in
    the paper); None turns that off.
    """

    n_adj: int = 2
    n_ac: int = 5
    max_minima: int | None = None
    frame_budget: int = 512
    force_2d: bool = False
    egomotion_2d: str = "auto"
    prefetch_batches: int = 1
    gap_min_s: float | None = 1.0
    egomotion: EgomotionConfig = field(default_factory=EgomotionConfig)


@dataclass
class StageTimings:
    """Where the stage's time went, in seconds; `compiles` counts distinct compiled shapes."""

    decode_s: float = 0.0
    compute_s: float = 0.0
    compile_s: float = 0.0
    compiles: int = 0
    clips: int = 0
    frames: int = 0


# The dynamics' static options as (name, value) pairs: hashable, so one jit argument carries them.
DynamicsOptions = tuple[tuple[str, object], ...]


@functools.partial(jax.jit, static_argnames=("dynamics", "ego"))
def _motion_3d(depth, boxes, box_valid, uv, uv_valid, length, intrinsics, *, dynamics, ego):
    options = dict(dynamics)
    wrist = backproject_clips(depth, uv, uv_valid, intrinsics)
    exclude = jax.vmap(batched_hand_exclusion)(depth, boxes, box_valid, wrist.depth)
    ego_out = egomotion_batch(
        depth, intrinsics, length, exclude, wrist.xyz, wrist.valid, config=ego
    )
    traj = batched_global_trajectory(
        wrist.xyz, wrist.valid, length, ego_out.poses, fps=options["fps"]
    )
    dyn = batched_dynamics(traj.points, traj.valid, length, **options)
    return wrist.xyz, wrist.valid, traj, ego_out, dyn


@functools.partial(jax.jit, static_argnames=("dynamics",))
def _motion_2d(uv, uv_motion, uv_valid, length, *, dynamics):
    # uv stays in each frame's image (crops are cut there); the speed is measured on uv_motion,
    # the wrist in frame 0's image plane when the 2D egomotion ran.
    traj = jax.vmap(fill_gaps)(uv, uv_valid, length)
    moved = jax.vmap(fill_gaps)(uv_motion, uv_valid, length)
    dyn = batched_dynamics(moved.points, uv_valid, length, **dict(dynamics))
    return traj, dyn


def _failed(entry_name: str, error: str, fps: float = 0.0) -> ClipMotion:
    empty = np.zeros((0,), np.float32)
    return ClipMotion(
        name=entry_name,
        mode="none",
        status="failed",
        error=error,
        fps=fps,
        num_frames=0,
        wrist_uv=np.zeros((0, 2), np.float32),
        wrist_cam=np.zeros((0, 3), np.float32),
        wrist_global=np.zeros((0, 3), np.float32),
        wrist_interpolated=np.zeros((0,), bool),
        poses=np.zeros((0, 4, 4), np.float32),
        speed=empty,
        speed_smooth=empty,
        minima=empty,
        candidates=np.zeros((0, 0), np.int32),
        weights=np.zeros((0, 0), np.float32),
        used_uniform=False,
    )


def _describe(exc: Exception) -> str:
    return f"{type(exc).__name__}: {exc}"


BatchKey = tuple[int, int, int, float, str]


def _batches(
    entries: Iterable[CorpusEntry], options: MotionOptions, failures: list[ClipMotion]
) -> Iterator[tuple[BatchKey, list[MotionInputs]]]:
    """Read clips into padded inputs and group them by bucket, size, fps and mode, streaming."""
    pending: dict[BatchKey, list[MotionInputs]] = {}
    for entry in entries:
        if entry.reader is None:
            failures.append(
                _failed(entry.name, _describe(entry.error or RuntimeError("unreadable")))
            )
            continue
        reader = entry.reader
        try:
            bucket = bucket_for(reader.num_frames, DEFAULT_BUCKETS)
            inputs = load_inputs(
                reader,
                bucket,
                use_depth=not options.force_2d,
                egomotion_2d=options.egomotion_2d,
            )
        except Exception as exc:  # a corrupt clip is recorded, never fatal
            failures.append(_failed(entry.name, _describe(exc), float(reader.meta.fps)))
            continue
        finally:
            reader.close()
        key = (bucket, inputs.height, inputs.width, inputs.fps, inputs.mode)
        group = pending.setdefault(key, [])
        group.append(inputs)
        if len(group) >= max(1, options.frame_budget // bucket):
            yield key, pending.pop(key)
    for key in sorted(pending):
        yield key, pending[key]


def _prefetch(iterator: Iterator, depth: int) -> Iterator:
    """Run `iterator` in a thread, `depth` items ahead, re-raising its errors here."""
    items: queue.Queue = queue.Queue(maxsize=max(1, depth))
    done = object()

    def worker() -> None:
        try:
            for item in iterator:
                items.put(item)
        except Exception as exc:  # handed to the consumer
            items.put(exc)
        items.put(done)

    threading.Thread(target=worker, name="egoloc-motion-prefetch", daemon=True).start()
    while True:
        item = items.get()
        if item is done:
            return
        if isinstance(item, Exception):
            raise item
        yield item


def _record(clip: MotionInputs, i: int, dyn, mode: str, **trajectory) -> ClipMotion:
    """One clip's record from row i of a batch's dynamics; `trajectory` holds the mode's arrays."""
    n = clip.length
    return ClipMotion(
        name=clip.name,
        mode=mode,
        status="ok",
        error=None,
        fps=clip.fps,
        num_frames=n,
        speed=dyn.speed[i][:n],
        speed_smooth=dyn.speed_smooth[i][:n],
        minima=dyn.minima_t[i][dyn.minima_mask[i]],
        candidates=dyn.candidates[i],
        weights=np.where(dyn.candidate_mask[i], dyn.weights[i], 0.0),
        used_uniform=bool(dyn.used_uniform[i]),
        **trajectory,
    )


def _records_3d(batch: list[MotionInputs], out) -> list[ClipMotion]:
    wrist_cam, _, traj, ego_out, dyn = jax.device_get(out)
    records = []
    for i, clip in enumerate(batch):
        n = clip.length
        flags = {
            "dynamics_status": int(dyn.status[i]),
            "registration_failed_pairs": int(ego_out.status.num_failed[i]),
            "registration_ok": bool(ego_out.status.ok[i]),
            "keyframes": int(ego_out.status.num_keyframes[i]),
            "wrist_valid_frames": int(np.sum(traj.valid[i][:n])),
            "intrinsics_guessed": clip.intrinsics_guessed,
        }
        records.append(
            _record(
                clip,
                i,
                dyn,
                "3d",
                wrist_uv=clip.wrist_uv[:n],
                wrist_cam=wrist_cam[i][:n],
                wrist_global=traj.points[i][:n],
                wrist_interpolated=traj.interpolated[i][:n],
                poses=ego_out.poses[i][:n],
                flags=flags,
            )
        )
    return records


def _records_2d(batch: list[MotionInputs], out) -> list[ClipMotion]:
    traj, dyn = jax.device_get(out)
    records = []
    for i, clip in enumerate(batch):
        n = clip.length
        nan3 = np.full((n, 3), np.nan, np.float32)
        flags = {
            "dynamics_status": int(dyn.status[i]),
            "wrist_valid_frames": int(np.sum(clip.wrist_valid[:n])),
            "intrinsics_guessed": clip.intrinsics_guessed,
            "no_depth": True,
            **(clip.egomotion_2d or {"egomotion_2d": "none"}),
        }
        records.append(
            _record(
                clip,
                i,
                dyn,
                "2d",
                wrist_uv=np.asarray(traj.points[i][:n]),
                wrist_cam=nan3,
                wrist_global=nan3,
                wrist_interpolated=traj.interpolated[i][:n],
                poses=np.broadcast_to(np.eye(4, dtype=np.float32), (n, 4, 4)).copy(),
                flags=flags,
            )
        )
    return records


def run_motion(
    entries: Iterable[CorpusEntry],
    options: MotionOptions | None = None,
    *,
    timings: StageTimings | None = None,
    on_record: Callable[[ClipMotion], None] | None = None,
) -> Iterator[ClipMotion]:
    """Yield one ClipMotion per clip (ok or failed), batch by batch."""
    options = options or MotionOptions()
    timings = timings if timings is not None else StageTimings()
    failures: list[ClipMotion] = []
    seen: set[tuple] = set()
    source = _batches(entries, options, failures)
    tick = time.perf_counter()
    for key, batch in _prefetch(source, options.prefetch_batches):
        timings.decode_s += time.perf_counter() - tick
        while failures:
            yield failures.pop(0)
        _, _, _, fps, mode = key
        arrays = stack_inputs(batch)
        # Pad every batch of a bucket to the bucket's full batch size: one compiled shape per
        # bucket, whatever the corpus size (padding rows repeat the last clip and are dropped).
        size = max(1, options.frame_budget // batch[0].bucket)
        arrays = {
            k: np.concatenate([v, np.repeat(v[-1:], size - len(batch), 0)])
            for k, v in arrays.items()
        }
        shape_key = (key, size)
        start = time.perf_counter()
        max_minima = options.max_minima or minima_slots(batch[0].bucket, fps)
        dynamics: DynamicsOptions = (
            ("fps", fps),
            ("n_adj", options.n_adj),
            ("n_ac", options.n_ac),
            ("max_minima", max_minima),
            ("gap_min_s", options.gap_min_s),
        )
        if mode == "3d":
            out = _motion_3d(
                jnp.asarray(arrays["depth"]),
                arrays["boxes"],
                arrays["box_valid"],
                arrays["wrist_uv"],
                arrays["wrist_valid"],
                arrays["length"],
                arrays["intrinsics"],
                ego=options.egomotion,
                dynamics=dynamics,
            )
        else:
            out = _motion_2d(
                arrays["wrist_uv"],
                arrays["wrist_uv_motion"],
                arrays["wrist_valid"],
                arrays["length"],
                dynamics=dynamics,
            )
        jax.block_until_ready(out)
        elapsed = time.perf_counter() - start
        if shape_key not in seen:
            seen.add(shape_key)
            timings.compiles += 1
            timings.compile_s += elapsed
        else:
            timings.compute_s += elapsed
        records = _records_3d(batch, out) if mode == "3d" else _records_2d(batch, out)
        timings.clips += len(records)
        timings.frames += sum(r.num_frames for r in records)
        for record in records:
            if on_record is not None:
                on_record(record)
            yield record
        tick = time.perf_counter()
    yield from failures
