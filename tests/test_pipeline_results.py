from pathlib import Path

import pytest

from egoloc_jax.pipeline.results import ResultsFile, read_results


def record(clip: str, trial: int, status: str = "ok") -> dict:
    return {
        "clip": clip,
        "trial": trial,
        "status": status,
        "error": None if status == "ok" else "boom",
        "mode": "3d",
        "contact": [3],
        "separation": [9],
        "segments": [[3, 9]],
        "calls": [],
        "usage": {"requests": 0},
    }


def test_resume_skips_ok_and_retries_failed(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    with ResultsFile(path) as results:
        results.append(record("a", 0))
        results.append(record("b", 0, status="failed"))
    with ResultsFile(path) as results:
        assert results.is_done("a", 0)
        assert not results.is_done("b", 0)
        assert not results.is_done("a", 1)


def test_torn_last_line_is_dropped_and_file_stays_valid(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    with ResultsFile(path) as results:
        results.append(record("a", 0))
    with path.open("a") as handle:
        handle.write('{"clip": "b", "tri')  # a kill mid-write
    with ResultsFile(path) as results:
        assert results.is_done("a", 0)
        results.append(record("c", 0))
    assert [r["clip"] for r in read_results(path)] == ["a", "c"]


def test_incomplete_record_is_refused(tmp_path: Path) -> None:
    with ResultsFile(tmp_path / "r.jsonl") as results, pytest.raises(ValueError, match="lacks"):
        results.append({"clip": "a", "trial": 0})
