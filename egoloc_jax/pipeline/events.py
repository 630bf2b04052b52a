"""From the localized transitions of one clip to its sorted events and in-contact segments.

Neighbouring velocity minima often lead the localizer to the same transition twice, and a VLM can
miss or double an event. This module turns whatever the per-minimum loop found into a consistent
timeline, by rules that are documented here and in the README:

- Merging: transitions of the same kind closer than `merge_within` frames are one transition; the
  merged frame is the lower median of the group.
- Pairing: walk the merged transitions in time order with an in-contact state.
  - a contact while apart opens a segment; a second contact while in contact is a doubled event
    and is dropped (the earlier one stands);
  - a separation while in contact closes the segment; a separation while apart is either the clip
    starting in contact (the first event of the clip: the segment starts at frame 0) or a doubled
    separation (dropped: the earlier one stands);
  - a segment still open at the end of the clip closes at `num_frames`.
  A segment is `[contact, separation]` with the separation exclusive: the hand is in contact on
  frames contact .. separation - 1, the convention of the ground truth (docs/vlm_contract.md).
- Unpaired events (`unpaired`): "drop" (the default) leaves a doubled event out of the event lists
  as well as the segments. "keep" leaves it out of the segments only: the contact and separation
  lists hold every merged transition. A doubled event is either a false one or the sign that its
  partner was missed; "drop" cannot tell them apart and, with a perfect judge on multi-interaction
  clips, throws away true transitions whose partner was missed (docs/manitil_notes.md).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

__all__ = ["UNPAIRED", "Timeline", "merge_transitions", "pair_segments"]

UNPAIRED = ("drop", "keep")


@dataclass(frozen=True)
class Timeline:
    """The events of one clip after merging and pairing."""

    contact: tuple[int, ...]
    separation: tuple[int, ...]
    segments: tuple[tuple[int, int], ...]
    # Doubled events left out of the segments, as (kind, frame).
    dropped: tuple[tuple[str, int], ...]


def merge_transitions(frames: Iterable[int], *, merge_within: int) -> list[int]:
    """Merge frames closer than `merge_within` to their neighbour into one, the group's lower median."""
    if merge_within < 0:
        raise ValueError(f"merge_within must be >= 0, got {merge_within}")
    ordered = sorted(int(f) for f in frames)
    merged: list[int] = []
    group: list[int] = []
    for frame in ordered:
        if group and frame - group[-1] >= merge_within:
            merged.append(group[(len(group) - 1) // 2])
            group = []
        group.append(frame)
    if group:
        merged.append(group[(len(group) - 1) // 2])
    return merged


def pair_segments(
    contacts: Iterable[int],
    separations: Iterable[int],
    *,
    num_frames: int,
    merge_within: int = 1,
    unpaired: str = "drop",
) -> Timeline:
    """Merge and pair the transitions of one clip (see the module docstring for the rules)."""
    if unpaired not in UNPAIRED:
        raise ValueError(f"unpaired: expected one of {list(UNPAIRED)}, got {unpaired!r}")
    if num_frames <= 0:
        raise ValueError(f"num_frames must be positive, got {num_frames}")
    merged_c = merge_transitions(contacts, merge_within=merge_within)
    merged_s = merge_transitions(separations, merge_within=merge_within)
    for kind, frames in (("contact", merged_c), ("separation", merged_s)):
        for f in frames:
            if not 0 <= f < num_frames:
                raise ValueError(f"{kind} frame {f} outside the clip's {num_frames} frames")
    # A contact and a separation on the same frame: the separation closes what was open before the
    # contact opens a new segment only if a segment is open; sorting separations first does that.
    events = sorted(
        [(f, 1, "contact") for f in merged_c] + [(f, 0, "separation") for f in merged_s]
    )
    segments: list[tuple[int, int]] = []
    kept_c: list[int] = []
    kept_s: list[int] = []
    dropped: list[tuple[str, int]] = []
    open_at: int | None = None
    for index, (frame, _, kind) in enumerate(events):
        if kind == "contact":
            if open_at is None:
                open_at = frame
                kept_c.append(frame)
            else:
                dropped.append((kind, frame))
        elif open_at is not None:
            if frame > open_at:
                segments.append((open_at, frame))
                kept_s.append(frame)
                open_at = None
            else:
                dropped.append((kind, frame))
        elif index == 0 and frame > 0:
            segments.append((0, frame))
            kept_s.append(frame)
        else:
            dropped.append((kind, frame))
    if open_at is not None:
        segments.append((open_at, num_frames))
    if unpaired == "keep":
        kept_c, kept_s = merged_c, merged_s
    return Timeline(
        contact=tuple(kept_c),
        separation=tuple(kept_s),
        segments=tuple(segments),
        dropped=tuple(dropped),
    )
