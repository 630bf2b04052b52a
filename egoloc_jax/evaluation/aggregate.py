"""From results.jsonl and a corpus's annotations to corpus figures.

Averaging: metrics are computed per clip and trial, averaged over the clips of each trial (a clip
whose metric is undefined, see `metrics`, is left out of that metric's average only), then given
as the mean and the standard deviation over trials (the paper's Table 5). A failed clip scores as
a clip with no prediction: failing never improves a figure.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from egoloc_jax.evaluation.metrics import METRIC_KEYS, score_clip
from egoloc_jax.io.types import Annotations

__all__ = ["CorpusScore", "GroundTruth", "score_results"]


@dataclass(frozen=True)
class GroundTruth:
    annotations: Annotations
    num_frames: int


@dataclass(frozen=True)
class CorpusScore:
    overall: dict[str, float | None]
    overall_std: dict[str, float | None]
    per_clip: dict[str, dict[str, float | None]]
    per_trial: dict[int, dict[str, float | None]]
    clips: int
    trials: int
    failed: int
    missing: int  # (clip, trial) pairs with ground truth but no result line

    def to_json(self) -> dict[str, Any]:
        return {
            "overall": self.overall,
            "overall_std": self.overall_std,
            "per_clip": self.per_clip,
            "per_trial": {str(k): v for k, v in self.per_trial.items()},
            "clips": self.clips,
            "trials": self.trials,
            "failed": self.failed,
            "missing": self.missing,
        }


def _mean(values: Iterable[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return sum(present) / len(present) if present else None


def _std(values: Iterable[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    if not present:
        return None
    mean = sum(present) / len(present)
    return math.sqrt(sum((v - mean) ** 2 for v in present) / len(present))


def score_results(
    records: Iterable[Mapping[str, Any]], truth: Mapping[str, GroundTruth]
) -> CorpusScore:
    """Score the latest record of every (clip, trial) against the ground truth of each clip."""
    latest: dict[tuple[str, int], Mapping[str, Any]] = {}
    for record in records:
        latest[(str(record["clip"]), int(record["trial"]))] = record
    trials = sorted({trial for _, trial in latest}) or [0]
    by_trial: dict[int, dict[str, dict[str, float | None]]] = defaultdict(dict)
    failed = missing = 0
    for clip, gt in truth.items():
        for trial in trials:
            record = latest.get((clip, trial))
            if record is None:
                missing += 1
            ok = record is not None and record.get("status") == "ok"
            failed += record is not None and not ok
            result = record if ok else {"contact": [], "separation": [], "segments": []}
            by_trial[trial][clip] = score_clip(
                pred_contact=list(result["contact"]),
                pred_separation=list(result["separation"]),
                pred_segments=list(result["segments"]),
                gt_contact=list(gt.annotations.contact),
                gt_separation=list(gt.annotations.separation),
                num_frames=gt.num_frames,
            ).values
    per_trial = {
        trial: {key: _mean(scores[key] for scores in clips.values()) for key in METRIC_KEYS}
        for trial, clips in by_trial.items()
    }
    overall = {key: _mean(per_trial[t][key] for t in per_trial) for key in METRIC_KEYS}
    overall_std = {key: _std(per_trial[t][key] for t in per_trial) for key in METRIC_KEYS}
    per_clip = {
        clip: {key: _mean(by_trial[t][clip][key] for t in by_trial) for key in METRIC_KEYS}
        for clip in truth
    }
    return CorpusScore(
        overall=overall,
        overall_std=overall_std,
        per_clip=per_clip,
        per_trial=per_trial,
        clips=len(truth),
        trials=len(trials),
        failed=failed,
        missing=missing,
    )
