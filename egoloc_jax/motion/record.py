"""The per-clip output of the motion stage: what `egoloc dynamics` writes and the pipeline reads."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from egoloc_jax.pipeline.localize import AnchorPool

__all__ = ["MOTION_FORMAT", "ClipMotion", "load_motion"]

MOTION_FORMAT = "egoloc-dynamics/1"


@dataclass(frozen=True)
class ClipMotion:
    """Hand motion and dynamics of one clip, trimmed to its frames (T = the clip's length).

    wrist_cam, wrist_global: [T, 3] metres (camera frame t; frame 0's camera). In "2d" mode they are
    NaN: the dynamics ran on wrist_uv [T, 2] pixels instead.
    poses: [T, 4, 4], poses[t] maps frame t's camera coordinates into frame 0's (identity in 2d mode).
    speed, speed_smooth: [T] (m/s in 3d, px/s in 2d). minima: [M] frame times (float).
    candidates, weights: [M', N_ac] anchor candidates per pool and their sampling weights (0 =
    masked); the pools are the minima, or uniform rows when the clip has no minimum.
    status: "ok" or "failed"; error: the reason, or None.
    """

    name: str
    mode: str
    status: str
    error: str | None
    fps: float
    num_frames: int
    wrist_uv: np.ndarray
    wrist_cam: np.ndarray
    wrist_global: np.ndarray
    wrist_interpolated: np.ndarray
    poses: np.ndarray
    speed: np.ndarray
    speed_smooth: np.ndarray
    minima: np.ndarray
    candidates: np.ndarray
    weights: np.ndarray
    used_uniform: bool
    flags: dict[str, Any] = field(default_factory=dict)

    def anchor_pools(self) -> list[AnchorPool]:
        """The candidate pools in time order, each with its positive-weight candidates (the
        minima's rows come first in `candidates`, then those of stretches without observations)."""
        pools = []
        for frames, weights in zip(self.candidates, self.weights, strict=True):
            keep = weights > 0
            if keep.any():
                pools.append(
                    AnchorPool(
                        frames=tuple(int(f) for f in frames[keep]),
                        weights=tuple(float(w) for w in weights[keep]),
                    )
                )
        return sorted(pools, key=lambda pool: min(pool.frames))

    def save(self, path: str | os.PathLike[str]) -> Path:
        target = Path(path)
        tmp = target.with_name(target.name + ".tmp.npz")
        np.savez_compressed(
            tmp,
            format=np.array(MOTION_FORMAT),
            name=np.array(self.name),
            mode=np.array(self.mode),
            status=np.array(self.status),
            error=np.array(self.error or ""),
            fps=np.array(self.fps),
            wrist_uv=self.wrist_uv,
            wrist_cam=self.wrist_cam,
            wrist_global=self.wrist_global,
            wrist_interpolated=self.wrist_interpolated,
            poses=self.poses,
            speed=self.speed,
            speed_smooth=self.speed_smooth,
            minima=self.minima,
            candidates=self.candidates,
            weights=self.weights,
            used_uniform=np.array(self.used_uniform),
            flags=np.array(json.dumps(self.flags, sort_keys=True)),
        )
        os.replace(tmp, target)
        return target


def load_motion(path: str | os.PathLike[str]) -> ClipMotion:
    """Read a record written by `ClipMotion.save`; errors name the file and the field."""
    source = Path(path)
    with np.load(source, allow_pickle=False) as data:
        if str(data.get("format", "")) != MOTION_FORMAT:
            raise ValueError(f"{source}: format: expected {MOTION_FORMAT}")
        error = str(data["error"]) or None
        return ClipMotion(
            name=str(data["name"]),
            mode=str(data["mode"]),
            status=str(data["status"]),
            error=error,
            fps=float(data["fps"]),
            num_frames=int(data["speed"].shape[0]),
            wrist_uv=data["wrist_uv"],
            wrist_cam=data["wrist_cam"],
            wrist_global=data["wrist_global"],
            wrist_interpolated=data["wrist_interpolated"],
            poses=data["poses"],
            speed=data["speed"],
            speed_smooth=data["speed_smooth"],
            minima=data["minima"],
            candidates=data["candidates"],
            weights=data["weights"],
            used_uniform=bool(data["used_uniform"]),
            flags=json.loads(str(data["flags"])),
        )
