import json
from pathlib import Path

import numpy as np

from egoloc_jax.cli import main
from egoloc_jax.io import Annotations, Clip, ClipMeta, Intrinsics, write_clip
from egoloc_jax.pipeline.results import ResultsFile


def tiny_clip(name: str, contact: int, separation: int) -> Clip:
    meta = ClipMeta(
        fps=5.0, width=16, height=12, num_frames=20, intrinsics=Intrinsics(20, 20, 8, 6)
    )
    rgb = np.zeros((20, 12, 16, 3), np.uint8)
    return Clip(name, meta, rgb, annotations=Annotations((contact,), (separation,)))


def test_eval_writes_overall_std_and_per_clip(tmp_path: Path, capsys) -> None:
    corpus = tmp_path / "corpus"
    write_clip(tiny_clip("a", 5, 10), corpus / "a")
    write_clip(tiny_clip("b", 8, 15), corpus / "b")
    out = tmp_path / "run"
    (out).mkdir()
    (out / "run.json").write_text(json.dumps({"vlm": {"kind": "sim"}}))
    base = {"status": "ok", "error": None, "mode": "3d", "calls": [], "usage": {}}
    with ResultsFile(out / "results.jsonl") as results:
        for trial, shift in ((0, 0), (1, 2)):
            results.append(base | {"clip": "a", "trial": trial, "contact": [5 + shift],
                                   "separation": [10], "segments": [[5 + shift, 10]]})  # fmt: skip
            results.append(base | {"clip": "b", "trial": trial, "contact": [8], "separation": [15],
                                   "segments": [[8, 15]]})  # fmt: skip
    assert main(["eval", str(out), "--gt", str(corpus)]) == 0
    printed = capsys.readouterr().out
    assert "simulated VLM" in printed
    figures = json.loads((out / "eval.json").read_text())
    keys = {"SR@1", "SR@3", "SR@5", "MAE", "MoF", "IoU", "miss_rate", "extra_rate"}
    assert set(figures["overall"]) == keys and set(figures["overall_std"]) == keys
    assert set(figures["per_clip"]) == {"a", "b"}
    assert figures["overall"]["SR@1"] == 0.875  # trial 1 misses a's contact by 2 frames
    assert figures["per_clip"]["b"]["MAE"] == 0.0
