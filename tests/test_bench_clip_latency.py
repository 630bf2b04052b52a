"""The latency benchmark's summary of a run."""

import json

import pytest

from benchmarks.bench_clip_latency import summarize
from egoloc_jax.pipeline.config import MethodConfig


def call(role: str, minimum: int) -> dict:
    return {"role": role, "minimum": minimum}


def test_summary_reads_a_run_and_refuses_one_with_no_finished_clip(tmp_path) -> None:
    ok = {
        "clip": "a",
        "trial": 0,
        "status": "ok",
        "calls": [call("discriminator", 0)] * 2 + [call("discriminator", 1)],
        "usage": {"calls": 3, "wall_s": 3.0},
    }
    other = ok | {"clip": "b", "usage": {"calls": 3, "wall_s": 5.0}}
    failed = {"clip": "c", "trial": 0, "status": "failed", "calls": [], "usage": {"wall_s": 0.0}}
    results = tmp_path / "results.jsonl"
    results.write_text("\n".join(json.dumps(x) for x in (ok, other, failed)) + "\n")
    row = summarize(MethodConfig(), results)
    assert row["clips"] == 2 and row["failed"] == 1
    assert row["calls_per_clip"] == 3 and row["chain_per_clip"] == 2
    assert row["latency_s_median"] == 4.0 and row["latency_s_mean"] == 4.0
    results.write_text(json.dumps(failed) + "\n")
    with pytest.raises(RuntimeError, match="no clip finished"):
        summarize(MethodConfig(), results)
