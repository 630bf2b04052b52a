"""From the localized transitions of one clip to its sorted events and in-contact segments.

Neighbouring velocity minima often lead the localizer to the same transition twice, and a VLM can
miss or double an event. This module turns whatever the per-minimum loop found into a consistent
timeline, by rules that are documented here and in the README:

- Merging: transitions of the same kind closer than `merge_within` frames are one transition; the
  merged frame is the lower median of the group.
- Confirmation: a transition may be marked confirmed (the checker accepted the localizer's first
  answer) or not (the feedback round's answer, which nobody checked, or a run without the
  checker). A merged group is confirmed if any member is, and its frame is then the lower median
  of its confirmed members. With no marks every transition counts as confirmed.
- Pairing: walk the merged transitions in time order with an in-contact state.
  - a contact while apart opens a segment; a second contact while in contact is a doubled event:
    one of the two is dropped, the unconfirmed one if only one is confirmed, else the later one
    (the earlier one stands);
  - a separation while in contact closes the segment; a separation while apart is either the clip
    starting in contact (the first event of the clip: the segment starts at frame 0) or a doubled
    separation: the unconfirmed one of the two is dropped, else the later one (a confirmed later
    separation moves the segment's end to it);
  - a segment still open at the end of the clip closes at `num_frames`.
  Which of a doubled event's two transitions stands can be decided by the caller instead
  (`prefer_later`): egoloc_jax.pipeline.localize asks the checker about a frame between them.
  A segment is `[contact, separation]` with the separation exclusive: the hand is in contact on
  frames contact .. separation - 1, the convention of the ground truth (docs/vlm_contract.md).
- Unpaired events (`unpaired`): "drop" (the default) leaves a doubled event out of the event lists
  as well as the segments. "keep" leaves it out of the segments only: the contact and separation
  lists hold every merged transition. A doubled event is either a false one or the sign that its
  partner was missed; "drop" cannot tell them apart and, with a perfect judge on multi-interaction
  clips, throws away true transitions whose partner was missed (docs/manitil_notes.md).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

__all__ = [
    "UNPAIRED",
    "PreferLater",
    "Timeline",
    "merge_confirmed",
    "merge_transitions",
    "order_rule",
    "pair_segments",
]

UNPAIRED = ("drop", "keep")

# (kind, earlier frame, later frame, earlier confirmed, later confirmed) -> the later one stands.
PreferLater = Callable[[str, int, int, bool, bool], bool]


def order_rule(kind: str, earlier: int, later: int, earlier_sure: bool, later_sure: bool) -> bool:
    """The default of a doubled event: a confirmed transition outranks an unconfirmed one, and
    between equals the earlier one stands."""
    return later_sure and not earlier_sure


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
    return [frame for frame, _ in merge_confirmed(frames, None, merge_within=merge_within)]


def merge_confirmed(
    frames: Iterable[int], confirmed: Iterable[bool] | None, *, merge_within: int
) -> list[tuple[int, bool]]:
    """Merge as `merge_transitions`, carrying each transition's confirmation (module docstring):
    a group is confirmed if any member is, and stands at the lower median of those members."""
    if merge_within < 0:
        raise ValueError(f"merge_within must be >= 0, got {merge_within}")
    frames = [int(f) for f in frames]
    marks = [True] * len(frames) if confirmed is None else [bool(c) for c in confirmed]
    if len(marks) != len(frames):
        raise ValueError(f"{len(marks)} confirmation marks for {len(frames)} transitions")
    ordered = sorted(zip(frames, marks, strict=True))
    merged: list[tuple[int, bool]] = []
    group: list[tuple[int, bool]] = []

    def close() -> None:
        sure = [f for f, c in group if c]
        members = sure or [f for f, _ in group]
        merged.append((members[(len(members) - 1) // 2], bool(sure)))

    for frame, mark in ordered:
        if group and frame - group[-1][0] >= merge_within:
            close()
            group = []
        group.append((frame, mark))
    if group:
        close()
    return merged


def pair_segments(
    contacts: Iterable[int],
    separations: Iterable[int],
    *,
    num_frames: int,
    merge_within: int = 1,
    unpaired: str = "drop",
    contact_confirmed: Iterable[bool] | None = None,
    separation_confirmed: Iterable[bool] | None = None,
    prefer_later: PreferLater = order_rule,
) -> Timeline:
    """Merge and pair the transitions of one clip (see the module docstring for the rules).

    contact_confirmed, separation_confirmed: one mark per transition, in the order given; None
    marks them all confirmed. prefer_later decides each doubled event (default `order_rule`).
    """
    if unpaired not in UNPAIRED:
        raise ValueError(f"unpaired: expected one of {list(UNPAIRED)}, got {unpaired!r}")
    if num_frames <= 0:
        raise ValueError(f"num_frames must be positive, got {num_frames}")
    marked_c = merge_confirmed(contacts, contact_confirmed, merge_within=merge_within)
    marked_s = merge_confirmed(separations, separation_confirmed, merge_within=merge_within)
    merged_c = [f for f, _ in marked_c]
    merged_s = [f for f, _ in marked_s]
    for kind, frames in (("contact", merged_c), ("separation", merged_s)):
        for f in frames:
            if not 0 <= f < num_frames:
                raise ValueError(f"{kind} frame {f} outside the clip's {num_frames} frames")
    # A contact and a separation on the same frame: the separation closes what was open before the
    # contact opens a new segment only if a segment is open; sorting separations first does that.
    events = sorted(
        [(f, 1, "contact", c) for f, c in marked_c] + [(f, 0, "separation", c) for f, c in marked_s]
    )
    segments: list[tuple[int, int]] = []
    kept_c: list[int] = []
    kept_s: list[int] = []
    dropped: list[tuple[str, int]] = []
    open_at: int | None = None
    open_sure = False  # the open segment's contact is confirmed
    end_sure = True  # the last segment's separation is confirmed
    for index, (frame, _, kind, sure) in enumerate(events):
        if kind == "contact":
            if open_at is None:
                open_at, open_sure = frame, sure
                kept_c.append(frame)
            elif prefer_later(kind, open_at, frame, open_sure, sure):
                dropped.append((kind, open_at))
                open_at, open_sure = frame, sure
                kept_c[-1] = frame
            else:
                dropped.append((kind, frame))
        elif open_at is not None:
            if frame > open_at:
                segments.append((open_at, frame))
                kept_s.append(frame)
                open_at, end_sure = None, sure
            else:
                dropped.append((kind, frame))
        elif index == 0 and frame > 0:
            segments.append((0, frame))
            kept_s.append(frame)
            end_sure = sure
        elif segments and prefer_later(kind, kept_s[-1], frame, end_sure, sure):
            dropped.append((kind, kept_s[-1]))
            segments[-1] = (segments[-1][0], frame)
            kept_s[-1] = frame
            end_sure = sure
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
