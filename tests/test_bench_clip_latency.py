"""The latency benchmark's count of calls that wait for one another."""

import json

import pytest

from benchmarks.bench_clip_latency import longest_chain, summarize
from egoloc_jax.pipeline.config import MethodConfig


def call(role: str, minimum: int) -> dict:
    return {"role": role, "minimum": minimum}


def test_egoloc_chain_is_the_longest_minimum_plus_the_checks_after_pairing() -> None:
    calls = (
        [call("discriminator", 0), call("localizer", 0), call("checker", 0)]
        + [call("discriminator", 1)] * 5  # an event-less minimum: five "neither"
        + [call("discriminator", 2), call("localizer", 2), call("checker", 2)]
        + [call("checker", -1)]  # a doubled event, decided after every minimum answered
    )
    assert longest_chain("egoloc", calls) == 6
    assert longest_chain("egoloc", []) == 0


def test_tpivot_and_greedy_chains_are_all_their_calls() -> None:
    # T-PIVOT numbers its grids as "minimum", but each one waits for the answer before it.
    grids = [call("tpivot", i) for i in (0, 1, 2, 3, 0, 1, 2)]
    assert longest_chain("tpivot", grids) == 7
    assert longest_chain("greedy", [call("greedy", 0)]) == 1


def test_summary_reads_a_run_and_refuses_one_with_no_finished_clip(tmp_path) -> None:
    ok = {
        "status": "ok",
        "calls": [call("discriminator", 0)] * 2 + [call("discriminator", 1)],
        "usage": {"wall_s": 3.0},
    }
    other = ok | {"usage": {"wall_s": 5.0}}
    failed = {"status": "failed", "calls": [], "usage": {"wall_s": 0.0}}
    results = tmp_path / "results.jsonl"
    results.write_text("\n".join(json.dumps(x) for x in (ok, other, failed)) + "\n")
    row = summarize(MethodConfig(), results)
    assert row["clips"] == 2 and row["failed"] == 1
    assert row["calls_per_clip"] == 3 and row["chain_per_clip"] == 2
    assert row["latency_s_median"] == 4.0 and row["latency_s_mean"] == 4.0
    results.write_text(json.dumps(failed) + "\n")
    with pytest.raises(RuntimeError, match="no clip finished"):
        summarize(MethodConfig(), results)
