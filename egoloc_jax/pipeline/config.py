"""Options of the EgoLoc method. Defaults are the paper's (Sec. 4.1.3)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["Feedback", "MethodConfig", "Sampling"]

Feedback = Literal["none", "check", "check+icl"]
Sampling = Literal["3d", "2d"]


@dataclass(frozen=True)
class MethodConfig:
    """How one trial localizes one clip.

    n_adj: the grid is n_adj x n_adj frames around the anchor (paper: 2 is best).
    n_ac: anchor candidates per velocity minimum, and so the most resamples per minimum.
    epsilon_px: the hand box is expanded by this many pixels for the discriminator's crops.
    feedback: "none" (first round only), "check" (a checker rejection triggers a second localizer
        round without a negative example), or "check+icl" (the paper: the second round carries the
        rejected frame as a negative in-context example).
    sampling: "3d" (the method; a clip without depth falls back to 2D and says so) or "2d"
        (SASS-2D: image-plane dynamics even when depth exists).
    merge_within_s: transitions of one kind closer than this are one (see pipeline.events).
    """

    n_adj: int = 2
    n_ac: int = 5
    epsilon_px: int = 10
    feedback: Feedback = "check+icl"
    sampling: Sampling = "3d"
    merge_within_s: float = 0.3

    def __post_init__(self) -> None:
        if not 1 <= self.n_adj <= 6:
            raise ValueError(f"n_adj must be in 1..6, got {self.n_adj}")
        if self.n_ac < 1:
            raise ValueError(f"n_ac must be >= 1, got {self.n_ac}")
        if self.epsilon_px < 0:
            raise ValueError(f"epsilon_px must be >= 0, got {self.epsilon_px}")
        if self.feedback not in ("none", "check", "check+icl"):
            raise ValueError(f"unknown feedback {self.feedback!r}")
        if self.sampling not in ("3d", "2d"):
            raise ValueError(f"unknown sampling {self.sampling!r}")

    @property
    def grid_frames(self) -> int:
        return self.n_adj * self.n_adj

    def merge_within_frames(self, fps: float) -> int:
        return max(1, round(self.merge_within_s * fps))
