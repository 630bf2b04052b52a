"""`egoloc paper` end to end at the smallest size: corpora, one run per variant, tables, report."""

import io
import json
from pathlib import Path

from egoloc_jax.evaluation.tables import SIMULATED_VLM_NOTE
from egoloc_jax.pipeline.results import read_results
from egoloc_jax.report.paper import PAPER_FORMAT, PaperOptions, run_paper


def test_paper_tiny_run_is_complete_and_resumable(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    log = io.StringIO()
    options = PaperOptions(
        out=out,
        desktil_per_level=1,
        trials=1,
        tables=("4",),
        size=(212, 120),
        workers=1,
        report_max_clips=2,
        stream=log,
    )
    payload = run_paper(options)

    # one corpus: a clip at each clutter level
    desk = payload["datasets"]["desktil"]
    assert set(payload["datasets"]) == {"desktil"}
    assert desk["clips"] == 3 and desk["clutter"] == {"low": 1, "mid": 1, "high": 1}
    assert sorted(p.name for p in (out / "corpora" / "desktil").iterdir()) == [
        "desktil_00000",
        "desktil_00001",
        "desktil_00002",
    ]
    # Table 4's three variants, each a run folder holding every clip-trial
    variants = payload["variants"]["desktil"]
    assert list(variants) == ["egoloc-fb-none", "egoloc-fb-check", "egoloc-nadj2"]
    for key, entry in variants.items():
        assert entry["status"] == "ok", entry.get("reason")
        run = out / entry["folder"]
        assert (run / "run.json").is_file()
        records = read_results(run / "results.jsonl")
        assert len(records) == 3 and all(r["status"] == "ok" for r in records)
        assert set(entry["overall"]) >= {"SR@1", "SR@5", "MAE", "MoF", "IoU"}
        assert set(entry["overall_std"]) == set(entry["overall"])
        assert {"calls", "calls_per_event", "prompt_tokens", "usd", "wall_s"} <= set(
            entry["efficiency"]["overall"]
        )
        assert (
            json.loads((run / "run.json").read_text())["method"]["feedback"]
            == {
                "egoloc-fb-none": "none",
                "egoloc-fb-check": "check",
                "egoloc-nadj2": "check+icl",
            }[key]
        )
    # the motion stage ran once: the later variants reused the first one's records
    first = out / variants["egoloc-fb-none"]["folder"]
    assert len(list((first / "dynamics").glob("*.npz"))) == 3
    assert variants["egoloc-fb-check"]["motion_from"] == variants["egoloc-nadj2"]["motion_from"]
    assert variants["egoloc-fb-check"]["run"]["motion_reused"] == 3

    saved = json.loads((out / "tables.json").read_text())
    assert saved["format"] == PAPER_FORMAT and saved["simulated_vlm"] is True
    (table,) = saved["tables"]
    assert table["id"] == "4" and SIMULATED_VLM_NOTE in table["caption"]
    assert [r["lead"] for r in table["blocks"][0]["rows"]] == [["✗", "✗"], ["✓", "✗"], ["✓", "✓"]]
    markdown = (out / "tables.md").read_text()
    assert "Table 4" in markdown and SIMULATED_VLM_NOTE in markdown and "DeskTIL-like" in markdown
    report = (out / "report.html").read_text()
    assert (
        "Table 4" in report and SIMULATED_VLM_NOTE in report and "data:image/png;base64," in report
    )
    text = log.getvalue()
    assert "[desktil 1/3] egoloc-fb-none: running 3 clips x 1 trials" in text
    assert "[desktil 3/3] egoloc-nadj2: done" in text

    # A rerun does no new work: every variant is finished and no results line is added.
    lines = {k: len(read_results(out / e["folder"] / "results.jsonl")) for k, e in variants.items()}
    again = io.StringIO()
    run_paper(PaperOptions(**{**options.__dict__, "stream": again, "report": False}))
    assert again.getvalue().count("finished before") == 3
    assert "synth desktil" not in again.getvalue()  # the corpus is not written again
    assert lines == {
        k: len(read_results(out / e["folder"] / "results.jsonl")) for k, e in variants.items()
    }


def test_paper_stops_when_a_variant_is_interrupted(tmp_path: Path, monkeypatch, capsys) -> None:
    """A signal that stops one variant's run stops the command: the partial run is not scored,
    no later variant starts, no tables are written, and the exit status is 128 + the signal."""
    import egoloc_jax.pipeline.runner as runner
    from egoloc_jax.cli import main

    real_run_corpus = runner.run_corpus
    started: list[str] = []

    def stopped_by_sigterm(corpus, out, **kwargs):
        started.append(Path(out).name)
        summary = real_run_corpus(corpus, out, **kwargs)
        summary.interrupted = "SIGTERM"  # as run_corpus reports a graceful stop
        return summary

    monkeypatch.setattr(runner, "run_corpus", stopped_by_sigterm)
    out = tmp_path / "paper"
    tiny = "--desktil-per-level 1 --trials 1 --tables 4 --size 212x120 --workers 1 --no-report"
    status = main(["paper", "--out", str(out), *tiny.split()])
    assert status == 128 + 15
    assert started == ["egoloc-fb-none"]
    assert not (out / "runs" / "desktil" / "egoloc-fb-check").exists()
    assert not (out / "tables.json").exists() and not (out / "tables.md").exists()
    captured = capsys.readouterr()
    assert "egoloc-fb-none: stopped by SIGTERM; rerun the same command to resume" in captured.err
    assert "egoloc-fb-none: done" not in captured.out
