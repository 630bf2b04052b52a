"""The paper's metrics (Sec. 4.1.2) for one clip: SR at tolerances, MAE, MoF and IoU.

Conventions (the paper leaves them open; these are ours, and the README repeats them):

- Matching: predicted and ground-truth transitions of each kind (contact, separation) are matched
  one to one by the Hungarian algorithm on |Δt| (scipy's linear_sum_assignment).
- SR@γ: the share of ground-truth transitions whose match lies within γ frames. An unmatched
  ground-truth transition is a miss: it counts in the denominator and never succeeds.
- MAE: the mean |Δt| over ground-truth transitions, where a missed transition costs the largest
  error any prediction inside the clip could have, max(t, T - 1 - t). A clip with no prediction
  therefore scores its worst MAE; it never drops out of the average.
- miss_rate: unmatched ground-truth transitions over ground-truth transitions. extra_rate:
  unmatched predictions over predictions (0 when there is none).
- MoF: in-contact frames predicted in contact over ground-truth in-contact frames (the paper's
  "frames within correctly estimated in-contact stages out of the total in-contact frames").
  IoU: in-contact frames, intersection over union. With no ground-truth contact frame, both are 1
  when the prediction has none either, else 0.
- A clip with no ground-truth transition has no SR, MAE or miss rate (None): there is nothing to
  find; its extra predictions still count in extra_rate, MoF and IoU.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ["GAMMAS", "METRIC_KEYS", "ClipScore", "match_transitions", "score_clip", "segment_mask"]

GAMMAS: tuple[int, ...] = (1, 3, 5)
METRIC_KEYS: tuple[str, ...] = (
    "SR@1",
    "SR@3",
    "SR@5",
    "MAE",
    "MoF",
    "IoU",
    "miss_rate",
    "extra_rate",
)


@dataclass(frozen=True)
class ClipScore:
    """Metrics of one clip and trial; None where a metric is undefined (see the module doc)."""

    values: dict[str, float | None]
    errors: tuple[int | None, ...]  # |Δt| per ground-truth transition, None for a miss
    num_gt: int
    num_pred: int


def match_transitions(predicted: Sequence[int], truth: Sequence[int]) -> list[tuple[int, int]]:
    """One-to-one pairs (pred index, truth index) minimising the total |Δt|."""
    if not predicted or not truth:
        return []
    cost = np.abs(np.subtract.outer(np.asarray(predicted, float), np.asarray(truth, float)))
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True)]


def segment_mask(segments: Sequence[Sequence[int]], num_frames: int) -> np.ndarray:
    """In-contact flags from [start, end) segments, clipped to the clip."""
    flags = np.zeros(num_frames, dtype=bool)
    for start, end in segments:
        flags[max(0, int(start)) : min(num_frames, int(end))] = True
    return flags


def truth_segments(contact: Sequence[int], separation: Sequence[int], num_frames: int) -> list:
    """Ground-truth segments: each contact paired with the first separation after it."""
    from egoloc_jax.pipeline.events import pair_segments

    return list(pair_segments(contact, separation, num_frames=num_frames, merge_within=0).segments)


def score_clip(
    *,
    pred_contact: Sequence[int],
    pred_separation: Sequence[int],
    pred_segments: Sequence[Sequence[int]],
    gt_contact: Sequence[int],
    gt_separation: Sequence[int],
    num_frames: int,
) -> ClipScore:
    errors: list[int | None] = []
    worst: list[int] = []
    unmatched_pred = 0
    for predicted, truth in ((pred_contact, gt_contact), (pred_separation, gt_separation)):
        pairs = match_transitions(list(predicted), list(truth))
        by_truth = {t: abs(int(predicted[p]) - int(truth[t])) for p, t in pairs}
        for index, frame in enumerate(truth):
            errors.append(by_truth.get(index))
            worst.append(max(int(frame), num_frames - 1 - int(frame)))
        unmatched_pred += len(predicted) - len(pairs)
    num_gt = len(errors)
    num_pred = len(pred_contact) + len(pred_separation)
    values: dict[str, float | None] = {}
    if num_gt:
        for gamma in GAMMAS:
            values[f"SR@{gamma}"] = sum(e is not None and e <= gamma for e in errors) / num_gt
        values["MAE"] = float(
            np.mean([w if e is None else e for e, w in zip(errors, worst, strict=True)])
        )
        values["miss_rate"] = sum(e is None for e in errors) / num_gt
    else:
        values.update({f"SR@{g}": None for g in GAMMAS} | {"MAE": None, "miss_rate": None})
    values["extra_rate"] = unmatched_pred / num_pred if num_pred else 0.0
    truth_flags = segment_mask(truth_segments(gt_contact, gt_separation, num_frames), num_frames)
    pred_flags = segment_mask(pred_segments, num_frames)
    inter = int(np.sum(truth_flags & pred_flags))
    union = int(np.sum(truth_flags | pred_flags))
    if truth_flags.any():
        values["MoF"] = inter / int(truth_flags.sum())
        values["IoU"] = inter / union
    else:
        values["MoF"] = values["IoU"] = 0.0 if pred_flags.any() else 1.0
    return ClipScore(values=values, errors=tuple(errors), num_gt=num_gt, num_pred=num_pred)
