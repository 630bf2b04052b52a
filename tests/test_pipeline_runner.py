"""The corpus runner end to end on a tiny synthetic corpus, with the simulated VLM over HTTP."""

import json
import shutil
from pathlib import Path

import pytest

from egoloc_jax.pipeline.results import REQUIRED_FIELDS, read_results
from egoloc_jax.pipeline.runner import RunOptions, VLMEndpoint, run_corpus
from egoloc_jax.simvlm import read_log
from egoloc_jax.synth import write_corpus


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("corpus")
    write_corpus(
        root, preset="desktil", clips=3, seed=5, size=(212, 120), workers=1, progress=False
    )
    return root


def stripped_copy(corpus: Path, target: Path) -> Path:
    """The corpus without annotations.json and gt/: what the pipeline is allowed to see."""
    shutil.copytree(corpus, target)
    for clip in target.iterdir():
        (clip / "annotations.json").unlink()
        shutil.rmtree(clip / "gt")
    return target


def comparable(records):
    keep = ("clip", "trial", "status", "mode", "contact", "separation", "segments")
    calls = lambda r: [(c["role"], c["anchor"], c["frames"], c["cache_key"]) for c in r["calls"]]  # noqa: E731
    return sorted((tuple(json.dumps(r[k]) for k in keep), json.dumps(calls(r))) for r in records)


def test_run_is_well_formed_resumable_and_blind_to_ground_truth(
    corpus: Path, tmp_path: Path
) -> None:
    options = RunOptions(trials=2, progress=False, concurrency=8)
    log = tmp_path / "sim.jsonl"
    summary = run_corpus(corpus, tmp_path / "run", vlm=VLMEndpoint(sim_log=log), options=options)
    records = read_results(tmp_path / "run" / "results.jsonl")
    assert summary.clips == 3 and len(records) == 6
    for record in records:
        assert set(REQUIRED_FIELDS) <= set(record)
        assert record["status"] == "ok", record["error"]
        assert record["mode"] == "3d"
        assert record["contact"] == sorted(record["contact"])
        assert all(a < b for a, b in record["segments"])
        assert all(
            {"role", "anchor", "frames", "answer", "cache_key"} <= set(c) for c in record["calls"]
        )
        assert record["usage"]["calls"] == len(record["calls"])
        # Each doubled event the checker decided: its question is among the calls.
        for kind, earlier, later, frame, _ in record["doubled_checks"]:
            assert earlier < frame < later and kind in ("contact", "separation")
            assert any(c["role"] == "checker" and c["frames"] == [frame] for c in record["calls"])
    answered = [e for e in read_log(log) if e.get("status") == 200]

    # Resume: every clip-trial is done, so nothing runs and the server hears nothing.
    again = run_corpus(corpus, tmp_path / "run", vlm=VLMEndpoint(sim_log=log), options=options)
    assert again.clip_trials_done == 0 and again.clip_trials_skipped == 6
    assert again.motion.clips == 0  # finished clips do not go through the motion stage again
    assert len([e for e in read_log(log) if e.get("status") == 200]) == len(answered)

    # A run stopped before a clip's last trial was written: the rerun redoes that clip-trial from
    # the motion record it saved, not through the motion stage, and sends nothing new (cached).
    lines = (tmp_path / "run" / "results.jsonl").read_text().splitlines(keepends=True)
    (tmp_path / "run" / "results.jsonl").write_text("".join(lines[:-1]))
    resumed = run_corpus(corpus, tmp_path / "run", vlm=VLMEndpoint(sim_log=log), options=options)
    assert resumed.clip_trials_done == 1 and resumed.motion_reused == 1
    assert resumed.motion.clips == 0 and resumed.requests == 0
    assert comparable(read_results(tmp_path / "run" / "results.jsonl")) == comparable(records)

    # The same run on a copy without annotations.json and gt/ gives identical results.
    blind = stripped_copy(corpus, tmp_path / "blind")
    run_corpus(blind, tmp_path / "run_blind", vlm=VLMEndpoint(), options=options)
    assert comparable(read_results(tmp_path / "run_blind" / "results.jsonl")) == comparable(records)

    # A second run over the same corpus reuses the first run's motion records, and agrees with it.
    reused = run_corpus(
        corpus,
        tmp_path / "run_reuse",
        vlm=VLMEndpoint(),
        options=RunOptions(
            trials=2, progress=False, concurrency=8, motion_dir=tmp_path / "run" / "dynamics"
        ),
    )
    assert reused.motion_reused == 3 and reused.motion.clips == 0
    assert comparable(read_results(tmp_path / "run_reuse" / "results.jsonl")) == comparable(records)


def test_motion_records_made_with_other_options_are_not_reused(
    corpus: Path, tmp_path: Path
) -> None:
    from egoloc_jax.motion.reuse import MotionReuse, write_motion_options
    from egoloc_jax.motion.stage import MotionOptions

    write_motion_options(tmp_path, MotionOptions(n_ac=3))
    assert MotionReuse(tmp_path, MotionOptions(n_ac=5)).load("any") is None
    with pytest.raises(FileNotFoundError, match="motion_dir"):
        MotionReuse(tmp_path / "missing", MotionOptions())


def test_corrupt_clip_is_recorded_as_failed_and_the_run_goes_on(
    corpus: Path, tmp_path: Path
) -> None:
    broken = tmp_path / "broken"
    shutil.copytree(corpus, broken)
    victim = sorted(broken.iterdir())[0]
    (victim / "depth" / "000003.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    run_corpus(
        broken, tmp_path / "run", vlm=VLMEndpoint(), options=RunOptions(trials=1, progress=False)
    )
    records = {r["clip"]: r for r in read_results(tmp_path / "run" / "results.jsonl")}
    assert len(records) == 3
    assert records[victim.name]["status"] == "failed"
    assert "000003.png" in records[victim.name]["error"]
    assert all(r["status"] == "ok" for name, r in records.items() if name != victim.name)


def test_localize_one_clip_as_a_library_call(corpus: Path) -> None:
    import egoloc_jax

    clip = sorted(corpus.iterdir())[1]
    records = egoloc_jax.localize(
        clip,
        vlm=egoloc_jax.VLMEndpoint(sim_error_scale=0.0),
        options=egoloc_jax.RunOptions(trials=2, progress=False),
    )
    assert [r["trial"] for r in records] == [0, 1]
    assert all(r["clip"] == clip.name and r["status"] == "ok" for r in records)


def test_localize_refuses_a_folder_that_is_not_a_clip(tmp_path: Path) -> None:
    import egoloc_jax

    with pytest.raises(FileNotFoundError, match=r"meta\.json"):
        egoloc_jax.localize(tmp_path)
