"""The three roles, judged from perceived contact states, then passed through the error model.

- Discriminator: the left crop's state against the right crop's: apart then touching is contact,
  touching then apart is separation. Touching in both, it tells which objects: the hand on an
  object at the left that sits untouched at the right (and on no new one) has let go of it,
  separation; on an object at the right that sat untouched at the left (and has let go of none),
  it has taken hold, contact; both or neither of these is no change, neither. A VLM reads a hand
  that let go of a cup and now hovers over the box beside it the same way.
- Localizer: the first tile where the state becomes in-contact (contact) or becomes not-in-contact
  after contact (separation). With no such change visible, the tile whose state is the most
  ambiguous, ties going to the middle. In the second round the rejected tile is never answered.
- Checker: yes when the frame shows what the target names: the hand touching an object (contact), or
  the hand free but still near the object (separation, "just released").

The ablations' discriminator views and the baselines' request kinds (docs/baselines.md):

- Discriminator shown one frame (the anchor): a single frame shows a state, not a change, so it
  answers the way a VLM plausibly reads a state as a transition: the hand touching an object is
  "contact" (it is taking hold), the hand free but near an object is "separation" (it has just
  let go, the checker's "just released" test), anything else "neither". Right when the anchor lies
  just after a contact or a separation; wrong, for example, on a frame in the middle of a grasp
  whose window holds the separation.
- Discriminator shown a grid: the states of the tiles in order; the first change between
  neighbouring tiles decides, read as in the two-crop view; no change: neither.
- T-PIVOT: the localizer's rule on T-PIVOT's grid (tiles abut; the numbers are in circles).
- GreedyVLM: every change of state along the whole-clip grid, as lists of contact tiles (first
  touching after apart) and separation tiles (first apart after touching).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from egoloc_jax.simvlm.errors import ErrorModel
from egoloc_jax.simvlm.images import decode_data_url, split_grid, split_pair
from egoloc_jax.simvlm.perception import ContactState, PerceptionParams
from egoloc_jax.simvlm.picture_memo import judge_contact_memoized
from egoloc_jax.simvlm.request import ParsedRequest, RequestError

__all__ = [
    "Judgement",
    "flag_change",
    "greedy_events",
    "judge_request",
    "localize",
    "state_change",
]

# How near a free hand must be to an object, as a fraction of the frame diagonal, for the checker to
# call it "just released".
RELEASE_NEAR_FRACTION = 0.12


@dataclass(frozen=True)
class Judgement:
    """An answer, with what it rests on. `perceived` is the answer before the error model."""

    role: str
    answer: dict[str, Any]
    perceived: str | int
    erred: bool
    states: tuple[ContactState, ...]
    image_sizes: tuple[tuple[int, int], ...]

    def content(self) -> str:
        return json.dumps(self.answer, separators=(", ", ": "))


def _word(state: ContactState) -> str:
    if not state.hand_visible:
        return "no hand"
    return "touching" if state.in_contact else "apart"


def localize(states: list[ContactState], target: str, rejected: int | None = None) -> int:
    """The 1-based tile a perfect judge answers for these per-tile states."""
    n = len(states)
    c = [s.in_contact for s in states]
    if target == "contact":
        preferred = [k for k in range(1, n) if c[k] and not c[k - 1]]
        preferred += [k for k in range(n) if c[k]]
    else:
        preferred = [k for k in range(1, n) if c[k - 1] and not c[k]]
    mid = (n - 1) / 2.0
    by_doubt = sorted(range(n), key=lambda k: (round(abs(states[k].score - 0.5), 3), abs(k - mid)))
    for k in preferred + by_doubt:
        if k + 1 != rejected:
            return k + 1
    return 1


def _decode_all(parsed: ParsedRequest) -> list[np.ndarray]:
    return [decode_data_url(part.url, field=part.field) for part in parsed.images]


def judge_request(
    parsed: ParsedRequest,
    key: str,
    errors: ErrorModel,
    params: PerceptionParams | None = None,
    images: list[np.ndarray] | None = None,
) -> Judgement:
    """Judge a parsed request. `key` (the request's content hash) seeds the error draw."""
    pictures = images if images is not None else _decode_all(parsed)
    sizes = tuple((int(im.shape[1]), int(im.shape[0])) for im in pictures)
    first = pictures[0]

    if parsed.role == "discriminator" and parsed.layout == "one":
        return _discriminate_one_frame(first, key, errors, params, sizes)
    if parsed.role == "discriminator" and parsed.layout == "grid":
        return _discriminate_grid(parsed, first, key, errors, params, sizes)
    if parsed.role == "tpivot":
        return _tpivot(parsed, first, key, errors, params, sizes)
    if parsed.role == "greedy":
        return _greedy(parsed, first, key, errors, params, sizes)

    if parsed.role == "discriminator":
        left, right = split_pair(first)
        sl, sr = judge_contact_memoized(left, params), judge_contact_memoized(right, params)
        return _discriminator_verdict(
            state_change(sl, sr),
            key,
            errors,
            (sl, sr),
            sizes,
            guess="The hand-object state seems to change between the crops; I judge {final}.",
            seen_text=f"Left (earlier): {sl.describe()}. Right (later): {sr.describe()}. ",
        )

    if parsed.role == "localizer":
        tiles, states = _grid_states(parsed, first, params)
        seen_tile = localize(states, parsed.target, parsed.rejected_tile)
        final_tile, erred = errors.localizer_answer(
            seen_tile, tiles, key, rejected=parsed.rejected_tile
        )
        seq = ", ".join(f"{k + 1} {_word(s)}" for k, s in enumerate(states))
        verb = "first touches the object" if parsed.target == "contact" else "first lets go"
        if erred:
            reasoning = f"Looking across the tiles, the hand {verb} around tile {final_tile}."
        else:
            reasoning = f"Tiles: {seq}. The hand {verb} in tile {final_tile}."
        if parsed.rejected_tile is not None:
            reasoning = f"Tile {parsed.rejected_tile} was rejected. " + reasoning
        return Judgement(
            "localizer",
            {"reasoning": reasoning, "frame": int(final_tile)},
            seen_tile,
            erred,
            tuple(states),
            sizes,
        )

    if parsed.role == "checker":
        s = judge_contact_memoized(first, params)
        if parsed.target == "contact":
            seen = "yes" if s.in_contact else "no"
        else:
            seen = "yes" if _is_released(s, first) else "no"
        final, erred = errors.checker_answer(seen, key)
        wanted = "touching the object" if parsed.target == "contact" else "just released"
        if erred:
            reasoning = f"The hand seems {'' if final == 'yes' else 'not '}{wanted}."
        else:
            reasoning = (
                f"The frame shows {s.describe()}; the hand is "
                + ("" if final == "yes" else "not ")
                + f"{wanted}."
            )
        return Judgement(
            "checker", {"reasoning": reasoning, "answer": final}, seen, erred, (s,), sizes
        )

    raise RequestError("response_format.json_schema.name", f"unknown role {parsed.role!r}")


_MEANING = {
    "contact": "The hand comes into contact.",
    "separation": "The hand lets go of the object.",
    "neither": "The hand-object state does not change.",
}


_ONE_FRAME_MEANING = {
    "contact": "The hand is taking hold of the object: contact.",
    "separation": "The hand has just let go of the object: separation.",
    "neither": "No change of contact is under way.",
}


def flag_change(before: bool, after: bool) -> str:
    """The transition between two in-contact states, as the discriminator names it."""
    if before == after:
        return "neither"
    return "contact" if after else "separation"


def state_change(before: ContactState, after: ContactState) -> str:
    """The transition between two perceived states, telling objects apart when the hand touches
    one in both (the module docstring)."""
    seen = flag_change(before.in_contact, after.in_contact)
    if seen != "neither" or not before.in_contact:
        return seen
    held, holds = set(before.objects_touched), set(after.objects_touched)
    let_go = (held - holds) & set(after.objects_seen)
    taken = (holds - held) & set(before.objects_seen)
    if let_go and not taken:
        return "separation"
    if taken and not let_go:
        return "contact"
    return "neither"


def _discriminator_verdict(
    seen: str,
    key: str,
    errors: ErrorModel,
    states: Sequence[ContactState],
    sizes: tuple[tuple[int, int], ...],
    *,
    guess: str,
    seen_text: str,
    meanings: Mapping[str, str] = _MEANING,
    **error_options: int,
) -> Judgement:
    """Every discriminator view ends alike: the seeded error draw, then the reasoning text (a
    vague `guess` when the answer was flipped, what was seen and what it means otherwise)."""
    final, erred = errors.discriminator_answer(seen, key, **error_options)
    reasoning = guess.format(final=final) if erred else seen_text + meanings[final]
    return Judgement(
        "discriminator",
        {"reasoning": reasoning, "answer": final},
        seen,
        erred,
        tuple(states),
        sizes,
    )


def _is_released(state: ContactState, image: np.ndarray) -> bool:
    near = RELEASE_NEAR_FRACTION * math.hypot(*image.shape[:2])
    released = state.hand_visible and state.object_visible and not state.in_contact
    return bool(released and state.gap_px <= near)


def _discriminate_one_frame(
    image: np.ndarray,
    key: str,
    errors: ErrorModel,
    params: PerceptionParams | None,
    sizes: tuple[tuple[int, int], ...],
) -> Judgement:
    s = judge_contact_memoized(image, params)
    if s.hand_visible and s.in_contact:
        seen = "contact"
    elif _is_released(s, image):
        seen = "separation"
    else:
        seen = "neither"
    return _discriminator_verdict(
        seen,
        key,
        errors,
        (s,),
        sizes,
        guess="From this one frame the hand seems to be in a {final} moment.",
        seen_text=f"The frame shows {s.describe()}. ",
        meanings=_ONE_FRAME_MEANING,
    )


def _grid_states(
    parsed: ParsedRequest, image: np.ndarray, params: PerceptionParams | None
) -> tuple[int, list[ContactState]]:
    if parsed.grid is None:
        raise RequestError("messages", f"the {parsed.role}'s text has no 'Layout: R x C grid' line")
    rows, cols = parsed.grid
    return rows * cols, [judge_contact_memoized(t, params) for t in split_grid(image, rows, cols)]


def _discriminate_grid(
    parsed: ParsedRequest,
    image: np.ndarray,
    key: str,
    errors: ErrorModel,
    params: PerceptionParams | None,
    sizes: tuple[tuple[int, int], ...],
) -> Judgement:
    tiles, states = _grid_states(parsed, image, params)
    seen = "neither"
    for k in range(1, tiles):
        seen = state_change(states[k - 1], states[k])
        if seen != "neither":
            break
    seq = ", ".join(f"{k + 1} {_word(s)}" for k, s in enumerate(states))
    return _discriminator_verdict(
        seen,
        key,
        errors,
        states,
        sizes,
        guess="Across the frames the contact seems to change; I judge {final}.",
        seen_text=f"Tiles: {seq}. ",
        grid_tiles=tiles,
    )


def _tpivot(
    parsed: ParsedRequest,
    image: np.ndarray,
    key: str,
    errors: ErrorModel,
    params: PerceptionParams | None,
    sizes: tuple[tuple[int, int], ...],
) -> Judgement:
    tiles, states = _grid_states(parsed, image, params)
    seen_tile = localize(states, parsed.target)
    final_tile, erred = errors.localizer_answer(seen_tile, tiles, key)
    verb = "first touches the object" if parsed.target == "contact" else "first lets go"
    if erred:
        reasoning = f"Looking across the sampled frames, the hand {verb} around frame {final_tile}."
    else:
        seq = ", ".join(f"{k + 1} {_word(s)}" for k, s in enumerate(states))
        reasoning = f"Frames: {seq}. The hand {verb} in frame {final_tile}."
    return Judgement(
        "tpivot",
        {"reasoning": reasoning, "frame": int(final_tile)},
        seen_tile,
        erred,
        tuple(states),
        sizes,
    )


def greedy_events(states: list[ContactState]) -> tuple[list[int], list[int]]:
    """(contact tiles, separation tiles), 1-based, of a perfect judge over a whole-clip grid."""
    c = [s.in_contact for s in states]
    contacts = [k + 1 for k in range(1, len(c)) if c[k] and not c[k - 1]]
    separations = [k + 1 for k in range(1, len(c)) if c[k - 1] and not c[k]]
    return contacts, separations


def _greedy(
    parsed: ParsedRequest,
    image: np.ndarray,
    key: str,
    errors: ErrorModel,
    params: PerceptionParams | None,
    sizes: tuple[tuple[int, int], ...],
) -> Judgement:
    tiles, states = _grid_states(parsed, image, params)
    seen_c, seen_s = greedy_events(states)
    final_c, erred_c = errors.events_answer(seen_c, tiles, key, "contact")
    final_s, erred_s = errors.events_answer(seen_s, tiles, key, "separation")
    erred = erred_c or erred_s
    if erred:
        reasoning = "Looking across the whole grid, the contact changes near the listed frames."
    else:
        seq = ", ".join(f"{k + 1} {_word(s)}" for k, s in enumerate(states))
        reasoning = f"Tiles: {seq}."
    return Judgement(
        "greedy",
        {"reasoning": reasoning, "contact": final_c, "separation": final_s},
        f"contact {seen_c} separation {seen_s}",
        erred,
        tuple(states),
        sizes,
    )
