"""The per-clip state machine of EgoLoc, stages 3 to 8 (paper Sec. 3.3 to 3.5).

For each velocity minimum: sample an anchor among its candidates (a sampled one leaves the pool),
ask the discriminator; on "neither" resample, at most n_ac times; otherwise ask the localizer, then
the checker; on a "no", run the second localizer round with the rejected frame as a negative
example, whose answer is final. The minima are independent of one another (each draws from its
own pool, seeded by its index), so they run concurrently: a clip waits for its longest chain of
calls, not for the sum of them, and the outcome and the recorded calls (in minimum order) are those
of the paper's one-after-another loop. Then merge and pair the events of all minima
(egoloc_jax.pipeline.events). Where two of them are one doubled event (two contacts with no separation between, or two
separations with no contact between), the checker is asked about the frame midway: the contact
state there says which of the two is the transition (MethodConfig.doubled); without a frame
between them, a transition the checker accepted outranks a second-round answer, which nobody
checked, and between equals the earlier one stands.

The VLM is reached through a `RoleCaller`, so this module knows nothing of HTTP, images or caches;
`egoloc_jax.pipeline.vlm_roles` is the implementation over the orchestrator.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeVar

import numpy as np

from egoloc_jax.pipeline.config import MethodConfig
from egoloc_jax.pipeline.events import Timeline, order_rule, pair_segments
from egoloc_jax.visual.window import Window, window_frames

__all__ = [
    "AnchorPool",
    "DrawAnchor",
    "Exchange",
    "Localization",
    "RoleCaller",
    "localize_minima",
]

_T = TypeVar("_T")


@dataclass(frozen=True)
class Exchange:
    """One VLM exchange, as recorded in the results' `calls`."""

    role: str
    minimum: int
    anchor: int
    frames: tuple[int, ...]
    answer: Any
    cache_key: str | None = None
    cached: bool = False
    usage: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "role": self.role,
            "minimum": self.minimum,
            "anchor": self.anchor,
            "frames": list(self.frames),
            "answer": self.answer,
            "cache_key": self.cache_key,
            "cached": self.cached,
            "usage": self.usage,
        }


class RoleCaller(Protocol):
    """The three VLM roles, for one clip and one trial."""

    async def discriminate(
        self, *, minimum: int, anchor: int, window: Window
    ) -> tuple[str, Exchange]: ...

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
        """round_index 1 is the first round; 2 the feedback round, which carries the rejected tile
        as a negative example when in-context learning is on, and None otherwise."""
        ...

    async def check(
        self, *, minimum: int, anchor: int, frame: int, transition: str
    ) -> tuple[bool, Exchange]: ...


@dataclass(frozen=True)
class AnchorPool:
    """The candidates of one velocity minimum: frame indices and their sampling weights."""

    frames: tuple[int, ...]
    weights: tuple[float, ...]


# (minimum index, attempt, weights, available mask) -> the chosen candidate's index.
DrawAnchor = Callable[[int, int, np.ndarray, np.ndarray], int]


@dataclass(frozen=True)
class Localization:
    """What one trial found in one clip."""

    timeline: Timeline
    calls: tuple[Exchange, ...]
    raw_contact: tuple[int, ...]
    raw_separation: tuple[int, ...]
    # Per raw transition: the checker accepted it (False: the feedback round's answer, or no check).
    raw_contact_confirmed: tuple[bool, ...] = ()
    raw_separation_confirmed: tuple[bool, ...] = ()
    # Per doubled event decided by the checker: (kind, earlier, later, frame shown, later stands).
    doubled_checks: tuple[tuple[str, int, int, int, bool], ...] = ()


async def localize_minima(
    pools: Sequence[AnchorPool],
    roles: RoleCaller,
    draw: DrawAnchor,
    *,
    num_frames: int,
    fps: float,
    config: MethodConfig,
) -> Localization:
    """Run stages 3 to 8 over every minimum of one clip, the minima concurrently."""
    stride = config.window_stride(fps)
    outcomes = await _all_or_cancel(
        [
            _localize_pool(
                m, pool, roles, draw, num_frames=num_frames, stride=stride, config=config
            )
            for m, pool in enumerate(pools)
        ]
    )
    calls: list[Exchange] = []
    found: dict[str, list[int]] = {"contact": [], "separation": []}
    confirmed: dict[str, list[bool]] = {"contact": [], "separation": []}
    for exchanges, event in outcomes:
        calls.extend(exchanges)
        if event is not None:
            transition, frame, accepted = event
            found[transition].append(frame)
            confirmed[transition].append(accepted)
    timeline, doubled_checks = await _pair_checking_doubles(
        found, confirmed, roles, calls, num_frames=num_frames, fps=fps, config=config
    )
    return Localization(
        timeline=timeline,
        calls=tuple(calls),
        raw_contact=tuple(found["contact"]),
        raw_separation=tuple(found["separation"]),
        raw_contact_confirmed=tuple(confirmed["contact"]),
        raw_separation_confirmed=tuple(confirmed["separation"]),
        doubled_checks=doubled_checks,
    )


async def _localize_pool(
    m: int,
    pool: AnchorPool,
    roles: RoleCaller,
    draw: DrawAnchor,
    *,
    num_frames: int,
    stride: int,
    config: MethodConfig,
) -> tuple[list[Exchange], tuple[str, int, bool] | None]:
    """One minimum: its calls in order, and the transition it found (kind, frame, checker
    accepted), or None when every anchor drawn was answered "neither"."""
    calls: list[Exchange] = []
    weights = np.asarray(pool.weights, dtype=np.float64)
    available = weights > 0
    for attempt in range(min(config.n_ac, len(pool.frames))):
        if not available.any():
            break
        index = draw(m, attempt, weights, available.copy())
        if not available[index]:
            raise RuntimeError(f"anchor sampler returned excluded candidate {index}")
        available[index] = False
        anchor = int(pool.frames[index])
        window = window_frames(anchor, config.n_adj, num_frames, stride=stride)
        transition, exchange = await roles.discriminate(minimum=m, anchor=anchor, window=window)
        calls.append(exchange)
        if transition not in ("contact", "separation"):
            continue  # "neither": resample from this minimum's remaining candidates
        frame, accepted = await _localize_with_feedback(
            roles, calls, m, anchor, window, transition, config
        )
        return calls, (transition, frame, accepted)
    return calls, None


async def _all_or_cancel(jobs: Sequence[Awaitable[_T]]) -> list[_T]:
    """Await every job concurrently, results in order. The first failure cancels the others and is
    raised as itself (a stopping run's Draining, an exhausted budget), not wrapped in a group."""
    tasks = [asyncio.ensure_future(job) for job in jobs]
    try:
        return list(await asyncio.gather(*tasks))
    except BaseException:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        raise


async def _pair_checking_doubles(
    found: dict[str, list[int]],
    confirmed: dict[str, list[bool]],
    roles: RoleCaller,
    calls: list[Exchange],
    *,
    num_frames: int,
    fps: float,
    config: MethodConfig,
) -> tuple[Timeline, tuple[tuple[str, int, int, int, bool], ...]]:
    """Pair the transitions, asking the checker about each doubled event it can decide.

    Pairing is replayed after every answer, because deciding one doubled event changes the state
    the later transitions meet; each question is asked once. A variant without the checker
    (feedback "none") keeps the order rule, so that its ablation adds no checker.
    """
    answers: dict[tuple[str, int, int], bool] = {}
    checks: list[tuple[str, int, int, int, bool]] = []
    ask = config.doubled == "check" and config.feedback != "none"
    pending: list[tuple[str, int, int]] = []

    def prefer_later(kind: str, earlier: int, later: int, e_sure: bool, l_sure: bool) -> bool:
        key = (kind, earlier, later)
        if key in answers:
            return answers[key]
        if ask and later - earlier >= 2:
            pending.append(key)
        return order_rule(kind, earlier, later, e_sure, l_sure)

    while True:
        pending.clear()
        timeline = pair_segments(
            found["contact"],
            found["separation"],
            num_frames=num_frames,
            merge_within=config.merge_within_frames(fps),
            unpaired=config.unpaired,
            contact_confirmed=confirmed["contact"],
            separation_confirmed=confirmed["separation"],
            prefer_later=prefer_later,
        )
        if not pending:
            return timeline, tuple(checks)
        kind, earlier, later = pending[0]
        # Midway, the state tells them apart: after a true contact the hand touches, after a
        # true separation it is apart; the checker's yes is that state for this transition.
        frame = (earlier + later) // 2
        accepted, exchange = await roles.check(
            minimum=-1, anchor=frame, frame=frame, transition=kind
        )
        calls.append(exchange)
        answers[(kind, earlier, later)] = not accepted
        checks.append((kind, earlier, later, frame, not accepted))


async def _localize_with_feedback(
    roles: RoleCaller,
    calls: list[Exchange],
    minimum: int,
    anchor: int,
    window: Window,
    transition: str,
    config: MethodConfig,
) -> tuple[int, bool]:
    """The transition's frame, and whether the checker accepted it."""
    tile, exchange = await roles.localize(
        minimum=minimum,
        anchor=anchor,
        window=window,
        transition=transition,
        round_index=1,
        rejected_tile=None,
    )
    calls.append(exchange)
    if config.feedback == "none":
        return window.transition_frame(tile), False
    # The checker is shown the frame the localizer picked; the reported frame is the transition's
    # estimate from that tile (the same frame unless the window is strided).
    accepted, exchange = await roles.check(
        minimum=minimum, anchor=anchor, frame=window.tile_frame(tile), transition=transition
    )
    calls.append(exchange)
    if accepted:
        return window.transition_frame(tile), True
    # One feedback round. With in-context learning (the paper's method) the rejected frame goes
    # with the grid as a negative example; with the visual check alone the localizer is asked again.
    second_tile, exchange = await roles.localize(
        minimum=minimum,
        anchor=anchor,
        window=window,
        transition=transition,
        round_index=2,
        rejected_tile=tile if config.feedback == "check+icl" else None,
    )
    calls.append(exchange)
    # One feedback round: the second answer is final, and unchecked.
    return window.transition_frame(second_tile), False
