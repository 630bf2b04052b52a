"""Accuracy of the motion stage against a synthetic clip's ground truth (`gt/`, annotations.json).

Only `egoloc dynamics --report` calls this: the pipeline never reads ground truth.

Figures per clip:
- drift_mm, drift_deg: the camera pose error at the last frame (translation, rotation angle) of
  the chained registration against the true poses;
- ate_mm: root mean square camera position error over the clip;
- wrist_mm: median distance between the estimated and the true global wrist (3d mode);
- recall@2, recall@5: the share of true contact and separation frames within ±2 and ±5 frames of
  some anchor candidate (pooled over the corpus in the summary).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from egoloc_jax.motion.record import ClipMotion

__all__ = ["clip_accuracy", "summarize_accuracy"]

TOLERANCES = (2, 5)


def _rotation_deg(r: np.ndarray) -> float:
    cos = (np.trace(r) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def clip_accuracy(motion: ClipMotion, clip_dir: Path) -> dict[str, Any] | None:
    """The clip's figures, or None when it has no ground truth."""
    gt = clip_dir / "gt"
    annotations = clip_dir / "annotations.json"
    if not annotations.is_file() or motion.status != "ok":
        return None
    events_json = json.loads(annotations.read_text())
    events = [int(t) for t in events_json.get("contact", []) + events_json.get("separation", [])]
    candidates = motion.candidates[motion.weights > 0].ravel()
    out: dict[str, Any] = {"events": len(events)}
    for tol in TOLERANCES:
        hits = [bool(np.any(np.abs(candidates - e) <= tol)) for e in events]
        out[f"hits@{tol}"] = int(sum(hits))
    if motion.mode == "3d" and (gt / "poses.npy").is_file():
        true_poses = np.load(gt / "poses.npy")
        est = motion.poses.astype(np.float64)
        err = np.linalg.inv(true_poses[-1]) @ est[-1]
        out["drift_mm"] = float(1000 * np.linalg.norm(err[:3, 3]))
        out["drift_deg"] = _rotation_deg(err[:3, :3])
        out["ate_mm"] = float(
            1000 * np.sqrt(np.mean(np.sum((est[:, :3, 3] - true_poses[:, :3, 3]) ** 2, axis=1)))
        )
        true_wrist = np.load(gt / "wrist_global.npy")
        distance = np.linalg.norm(motion.wrist_global - true_wrist, axis=1)
        out["wrist_mm"] = float(1000 * np.nanmedian(distance))
    return out


def summarize_accuracy(per_clip: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Corpus figures: pooled recall, and the median and mean of the per-clip errors."""
    rows = list(per_clip.values())
    events = sum(r["events"] for r in rows)
    out: dict[str, Any] = {"clips": len(rows), "events": events}
    for tol in TOLERANCES:
        out[f"recall@{tol}"] = sum(r[f"hits@{tol}"] for r in rows) / events if events else None
    for key in ("drift_mm", "drift_deg", "ate_mm", "wrist_mm"):
        values = np.array([r[key] for r in rows if key in r], float)
        values = values[np.isfinite(values)]
        nan_clips = sum(1 for r in rows if key in r and not np.isfinite(r[key]))
        out[key] = (
            {
                "median": float(np.median(values)),
                "mean": float(np.mean(values)),
                "non_finite": nan_clips,
            }
            if len(values)
            else None
        )
    return out
