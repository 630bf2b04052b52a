"""A judge that answers every role from the ground truth: the check of EgoLoc's logic.

The simulated VLM judges pixels, as a VLM does, so even at zero injected error it makes the 2D
mistakes a picture invites (a hand lifted just above an object, or passing in front of a
distractor, looks like a grip). This judge sees the clip's true in-contact flags instead, so every
answer is right by construction: what EgoLoc still misses with it is lost by the method's own logic
(the sampling, the anchor windows, the resampling, the merging and the pairing), never by the judge.

It implements the pipeline's `RoleCaller` (egoloc_jax.pipeline.localize) and is evaluation-only: it
reads annotations.json through the ground truth, which the pipeline never does. Its rules are the
simulated VLM's (egoloc_jax.simvlm.judge) with true states in place of perceived ones:

- discriminator: the state at the window's first frame against its last: apart then in contact is
  "contact", in contact then apart is "separation", no change is "neither";
- localizer: the first tile where the state becomes the target's (in contact for a contact, apart
  after contact for a separation), never the rejected tile of a second round; with no such change,
  the first tile in the target state, else the anchor's tile;
- checker: yes when the frame is in the target's state (in contact for a contact, apart for a
  separation).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from egoloc_jax.evaluation.metrics import segment_mask, truth_segments
from egoloc_jax.io.types import Annotations
from egoloc_jax.pipeline.localize import Exchange
from egoloc_jax.visual.window import Window

__all__ = ["PerfectJudge", "in_contact_flags"]


def in_contact_flags(annotations: Annotations, num_frames: int) -> np.ndarray:
    """[T] bool: the hand is in contact on frame t (separation frames are already apart)."""
    segments = truth_segments(list(annotations.contact), list(annotations.separation), num_frames)
    return segment_mask(segments, num_frames).astype(bool)


class PerfectJudge:
    """RoleCaller whose answers come from the true in-contact flags of one clip."""

    def __init__(self, in_contact: Sequence[bool] | np.ndarray) -> None:
        self.in_contact = np.asarray(in_contact, dtype=bool)
        if self.in_contact.ndim != 1 or not len(self.in_contact):
            raise ValueError("in_contact: expected a non-empty [T] flag array")

    def _state(self, frame: int) -> bool:
        if not 0 <= frame < len(self.in_contact):
            raise ValueError(f"frame {frame} outside the clip's {len(self.in_contact)} frames")
        return bool(self.in_contact[frame])

    @staticmethod
    def _exchange(
        role: str, minimum: int, anchor: int, frames: Sequence[int], answer: dict
    ) -> Exchange:
        return Exchange(
            role=role, minimum=minimum, anchor=anchor, frames=tuple(frames), answer=answer
        )

    async def discriminate(
        self, *, minimum: int, anchor: int, window: Window
    ) -> tuple[str, Exchange]:
        before, after = self._state(window.first), self._state(window.last)
        verdict = "neither"
        if not before and after:
            verdict = "contact"
        elif before and not after:
            verdict = "separation"
        exchange = self._exchange(
            "discriminator",
            minimum,
            anchor,
            (window.first, window.last),
            {"answer": verdict, "reasoning": "true in-contact flags"},
        )
        return verdict, exchange

    def _tile(self, window: Window, transition: str, rejected_tile: int | None) -> int:
        target = transition == "contact"
        states = [self._state(f) for f in window.frames]
        allowed = [k for k in range(1, window.n_tiles + 1) if k != rejected_tile]
        for k in allowed:
            if k >= 2 and states[k - 1] == target and states[k - 2] != target:
                return k
        for k in allowed:
            if states[k - 1] == target:
                return k
        return window.anchor_tile if window.anchor_tile in allowed else allowed[0]

    async def localize(
        self,
        *,
        minimum: int,
        anchor: int,
        window: Window,
        transition: str,
        round_index: int,
        rejected_tile: int | None,
    ) -> tuple[int, Exchange]:
        tile = self._tile(window, transition, rejected_tile)
        role = "localizer" if round_index == 1 else "localizer_round2"
        exchange = self._exchange(
            role, minimum, anchor, window.frames, {"frame": tile, "reasoning": "true flags"}
        )
        return tile, exchange

    async def check(
        self, *, minimum: int, anchor: int, frame: int, transition: str
    ) -> tuple[bool, Exchange]:
        accepted = self._state(frame) == (transition == "contact")
        exchange = self._exchange(
            "checker",
            minimum,
            anchor,
            (frame,),
            {"answer": "yes" if accepted else "no", "reasoning": "true in-contact flags"},
        )
        return accepted, exchange
