"""Options of the EgoLoc method and of its baselines and ablations. Defaults are the paper's
(Sec. 4.1.3); docs/baselines.md describes every variant."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from egoloc_jax.pipeline.events import UNPAIRED

__all__ = [
    "Anchors",
    "DiscView",
    "Doubled",
    "Feedback",
    "MethodConfig",
    "Sampling",
    "Strategy",
    "Unpaired",
]

Feedback = Literal["none", "check", "check+icl"]
Sampling = Literal["3d", "2d"]
Strategy = Literal["egoloc", "tpivot", "greedy", "threshold"]
Anchors = Literal["sass", "random"]
DiscView = Literal["boundary", "anchor", "grid"]
Unpaired = Literal["drop", "keep"]
Doubled = Literal["check", "order"]

STRATEGIES = ("egoloc", "tpivot", "greedy", "threshold")
ANCHORS = ("sass", "random")
DISC_VIEWS = ("boundary", "anchor", "grid")
DOUBLED = ("check", "order")


@dataclass(frozen=True)
class MethodConfig:
    """How one trial localizes one clip.

    strategy: "egoloc" (the paper's method), or a baseline of its Table 1: "tpivot" (iterative
        uniform grids over the clip, N_adj x N_adj), "greedy" (GreedyVLM: every frame in one grid,
        one request) or "threshold" (thumb-index distance with hysteresis; no VLM).
    anchors: "sass" (the anchor pools of the self-adaptive sampling) or "random" (EgoLoc w/o SASS:
        as many pools of N_ac uniformly random frames, seeded per trial and clip).
    disc_view: what the discriminator is shown (Table 3): "boundary" (the paper's: hand crops of
        the window's first and last frames), "anchor" (the anchor frame alone) or "grid" (the
        window's N_adj x N_adj grid).
    n_adj: the grid is n_adj x n_adj frames around the anchor (paper: 2 is best); T-PIVOT's grid.
    n_ac: anchor candidates per velocity minimum, and so the most resamples per minimum.
    epsilon_px: the hand box is expanded by this many pixels for the discriminator's crops.
    feedback: "none" (first round only), "check" (a checker rejection triggers a second localizer
        round without a negative example), or "check+icl" (the paper: the second round carries the
        rejected frame as a negative in-context example).
    sampling: "3d" (the method; a clip without depth falls back to 2D and says so) or "2d"
        (SASS-2D: image-plane dynamics even when depth exists).
    merge_within_s: transitions of one kind closer than this are one (see pipeline.events).
    window_stride_s: spacing of the window's frames, in seconds (CLI: --window-stride-s). 0, the
        default, is the paper's reading of "adjacent frames": consecutive frames, whatever the
        frame rate. A positive value is an opt-in deviation for high frame rates: the frames are
        round(window_stride_s * fps) apart (at least 1), so 0.2 keeps 5 fps clips (DeskTIL)
        consecutive and spaces 30 fps ones (ManiTIL) 6 frames apart (docs/manitil_notes.md).
    unpaired: what pairing does with a doubled event (CLI: --unpaired): "drop" (the default)
        leaves it out of the reported transitions; "keep" reports every merged transition and
        leaves it out of the in-contact segments only (pipeline.events).
    doubled: which transition of a doubled event stands (CLI: --doubled). "check" (the default):
        the checker is shown the frame midway between the two and asked the contact state there
        (for two contacts: touching means the earlier one stands; for two separations: apart means
        the earlier one stands), one call per doubled event; two transitions with no frame
        between them, and variants without the checker (feedback "none"), fall back to "order":
        the checker-confirmed one outranks the feedback round's unchecked answer, and between
        equals the earlier stands.
        Not in the paper, which does not say how a doubled event is resolved.
    """

    n_adj: int = 2
    n_ac: int = 5
    epsilon_px: int = 10
    feedback: Feedback = "check+icl"
    sampling: Sampling = "3d"
    merge_within_s: float = 0.3
    strategy: Strategy = "egoloc"
    anchors: Anchors = "sass"
    disc_view: DiscView = "boundary"
    window_stride_s: float = 0.0
    unpaired: Unpaired = "drop"
    doubled: Doubled = "check"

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
        if self.strategy not in STRATEGIES:
            raise ValueError(f"strategy: expected one of {list(STRATEGIES)}, got {self.strategy!r}")
        if self.anchors not in ANCHORS:
            raise ValueError(f"anchors: expected one of {list(ANCHORS)}, got {self.anchors!r}")
        if self.disc_view not in DISC_VIEWS:
            raise ValueError(
                f"disc_view: expected one of {list(DISC_VIEWS)}, got {self.disc_view!r}"
            )
        if self.unpaired not in UNPAIRED:
            raise ValueError(f"unpaired: expected one of {list(UNPAIRED)}, got {self.unpaired!r}")
        if self.doubled not in DOUBLED:
            raise ValueError(f"doubled: expected one of {list(DOUBLED)}, got {self.doubled!r}")
        if not self.window_stride_s >= 0:
            raise ValueError(f"window_stride_s must be >= 0, got {self.window_stride_s}")
        if self.strategy == "tpivot" and not 2 <= self.n_adj <= 4:
            raise ValueError(f"n_adj: T-PIVOT takes a 2..4 grid (the paper's), got {self.n_adj}")
        if self.strategy != "egoloc" and (self.anchors != "sass" or self.disc_view != "boundary"):
            raise ValueError(
                f"anchors/disc_view: ablations of EgoLoc, not of strategy {self.strategy!r}"
            )

    @property
    def grid_frames(self) -> int:
        return self.n_adj * self.n_adj

    def merge_within_frames(self, fps: float) -> int:
        return max(1, round(self.merge_within_s * fps))

    def window_stride(self, fps: float) -> int:
        """Frames between the window's tiles at this frame rate (1: consecutive, the paper's)."""
        if self.window_stride_s <= 0:
            return 1
        return max(1, round(self.window_stride_s * fps))

    @property
    def name(self) -> str:
        """The variant, readably, for run.json and the tables (e.g. "T-PIVOT (N_adj=3)")."""
        if self.strategy == "tpivot":
            return f"T-PIVOT (N_adj={self.n_adj})"
        if self.strategy == "greedy":
            return "GreedyVLM"
        if self.strategy == "threshold":
            return "Threshold"
        parts = []
        if self.anchors == "random":
            parts.append("w/o SASS")
        elif self.sampling == "2d":
            parts.append("SASS-2D")
        if self.n_adj != 2:
            parts.append(f"(N_adj={self.n_adj})")
        if self.disc_view != "boundary":
            parts.append(f"disc={self.disc_view}")
        if self.feedback != "check+icl":
            parts.append(f"feedback={self.feedback}")
        if self.window_stride_s > 0:
            parts.append(f"stride={self.window_stride_s:g}s")
        if self.unpaired != "drop":
            parts.append(f"unpaired={self.unpaired}")
        if self.doubled != "check":
            parts.append(f"doubled={self.doubled}")
        return " ".join(["EgoLoc", *parts]) if parts else "EgoLoc (N_adj=2)"
