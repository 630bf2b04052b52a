"""The library entry points: one clip, or a whole corpus."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from egoloc_jax.pipeline.results import read_results
from egoloc_jax.pipeline.runner import RunOptions, VLMEndpoint, run_corpus

__all__ = ["localize", "run_corpus"]


def localize(
    clip: str | Path,
    *,
    vlm: VLMEndpoint | None = None,
    options: RunOptions | None = None,
    out: str | Path | None = None,
) -> list[dict[str, Any]]:
    """Localize the contacts and separations of one clip folder; one record per trial.

    Each record is a results.jsonl line (DESIGN.md section 3): `contact`, `separation`, `segments`,
    `status`, `mode`, `calls` and `usage`. With `out`, the run's files (cache, prompts, motion
    record) are kept there and a second call resumes from them; without it they go to a temporary
    folder that is removed.
    """
    clip_path = Path(clip)
    if not (clip_path / "meta.json").is_file():
        raise FileNotFoundError(f"{clip_path}: not a clip folder (no meta.json)")
    if out is not None:
        run_corpus([clip_path], out, vlm=vlm, options=options)
        return _records_of(Path(out), clip_path.name)
    with tempfile.TemporaryDirectory(prefix="egoloc-") as tmp:
        run_corpus([clip_path], tmp, vlm=vlm, options=options)
        return _records_of(Path(tmp), clip_path.name)


def _records_of(out: Path, name: str) -> list[dict[str, Any]]:
    latest: dict[int, dict[str, Any]] = {}
    for record in read_results(out / "results.jsonl"):
        if record["clip"] == name:
            latest[int(record["trial"])] = record
    return [latest[t] for t in sorted(latest)]
