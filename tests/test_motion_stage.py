"""The motion stage over a small corpus: 2D mode, batching, failures, and one compile per bucket."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from egoloc_jax.io.corpus import iter_corpus
from egoloc_jax.motion.buckets import bucket_for, plan_batches
from egoloc_jax.motion.record import load_motion
from egoloc_jax.motion.stage import MotionOptions, StageTimings, run_motion
from egoloc_jax.synth import write_corpus


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("motion")
    write_corpus(
        root, preset="desktil", clips=5, seed=9, size=(212, 120), workers=1, progress=False
    )
    return root


def test_buckets_hold_their_lengths() -> None:
    assert bucket_for(30) == 32 and bucket_for(32) == 32 and bucket_for(33) == 64
    assert bucket_for(5000) == 8192
    batches = list(plan_batches([("a", 30), ("b", 31), ("c", 300)], frame_budget=64))
    assert [(b.bucket, b.items) for b in batches] == [(32, ("a", "b")), (512, ("c",))]
    with pytest.raises(ValueError):
        bucket_for(0)


def test_second_batch_of_a_bucket_reuses_the_compiled_function(
    corpus: Path, tmp_path: Path
) -> None:
    timings = StageTimings()
    # frame_budget 64 and 30-frame clips (bucket 32): batches of 2, so 5 clips make 3 batches.
    options = MotionOptions(force_2d=True, frame_budget=64)
    records = list(run_motion(iter_corpus(corpus), options, timings=timings))
    assert len(records) == 5 and all(r.status == "ok" and r.mode == "2d" for r in records)
    assert timings.compiles == 1
    for record in records:
        assert record.speed.shape == (record.num_frames,)
        assert np.isnan(record.wrist_global).all()  # no depth was used: no 3D trajectory
        assert record.flags["no_depth"] is True
        assert record.anchor_pools(), "every clip has at least one pool of candidates"
        saved = load_motion(record.save(tmp_path / f"{record.name}.npz"))
        np.testing.assert_array_equal(saved.candidates, record.candidates)
        assert saved.mode == "2d" and saved.flags == record.flags


def test_a_clip_without_hands_fails_alone(corpus: Path, tmp_path: Path) -> None:
    broken = tmp_path / "broken"
    shutil.copytree(corpus, broken)
    victim = sorted(broken.iterdir())[2]
    (victim / "hands.json").unlink()
    records = {r.name: r for r in run_motion(iter_corpus(broken), MotionOptions(force_2d=True))}
    assert len(records) == 5
    assert records[victim.name].status == "failed"
    assert "hands.json" in records[victim.name].error
    assert sum(r.status == "ok" for r in records.values()) == 4


def test_minima_slots_hold_every_minimum_of_a_long_clip() -> None:
    # A wrist that stops every second for 51 s at 10 fps: about 50 minima, over the old fixed
    # cap of 32 (which kept only the earliest, so late events had no candidate at all).
    import functools

    import jax
    from egoloc_jax.kernels.dynamics import STATUS_OVERFLOW, clip_dynamics

    from egoloc_jax.motion.stage import minima_slots

    fps, n = 10.0, 512
    t = np.arange(n) / fps
    x = 0.1 * (t - np.sin(2 * np.pi * t) / (2 * np.pi))  # speed 0 every second
    wrist = np.stack([x, np.zeros(n), np.full(n, 0.5)], axis=1).astype(np.float32)
    slots = minima_slots(bucket_for(n), fps)
    assert slots >= bucket_for(n) / (0.25 * fps) and minima_slots(32, 5.0) == 32

    def dynamics(cap: int):
        run = jax.jit(functools.partial(clip_dynamics, fps=fps, max_minima=cap))
        return run(wrist, np.ones(n, bool), n)

    out = dynamics(slots)
    found = np.asarray(out.minima_t)[np.asarray(out.minima_mask)]
    assert int(out.status) & STATUS_OVERFLOW == 0
    assert len(found) >= 45 and found.max() > 0.95 * n, (len(found), found.max())
    assert int(dynamics(32).status) & STATUS_OVERFLOW
