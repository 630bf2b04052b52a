"""What a run spent: VLM calls, calls per true event, the longest chain of calls, image (prompt)
tokens, cost and wall time.

Read from the results' `usage` (and `calls`) of each clip and trial. Per clip the figures are the
mean over its trials; the corpus figures are the mean per clip of each trial, given as the mean and
the standard deviation over trials, like the accuracy figures (aggregate.py). `calls_per_event` is
the calls of a trial over the true transitions (contacts plus separations) of the clips it covers;
it needs the ground truth and is None without it or where a clip has no true transition.
With the simulated VLM, tokens and cost are what GPT-4o would bill for the same images.

`chain_calls` is what a clip waits for, counted in calls rather than seconds, so that it does not
depend on the load a run was under: the longest run of calls that each wait for the one before.
EgoLoc's velocity minima are independent (egoloc_jax.pipeline.localize runs them concurrently), so
its chain is its longest minimum plus the doubled-event checks made after pairing; every call of
T-PIVOT waits for the grid before it, and GreedyVLM makes one.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["EFFICIENCY_KEYS", "Efficiency", "longest_chain", "run_efficiency"]

# EgoLoc's roles within one velocity minimum, as the results name them (docs/baselines.md); its
# calls with a minimum below 0 come after pairing.
_PER_MINIMUM_ROLES = frozenset({"discriminator", "localizer", "checker", "localizer_round2"})

EFFICIENCY_KEYS: tuple[str, ...] = (
    "calls",
    "calls_per_event",
    "chain_calls",
    "requests",
    "prompt_tokens",
    "completion_tokens",
    "usd",
    "wall_s",
)


@dataclass(frozen=True)
class Efficiency:
    per_clip: dict[str, dict[str, float | None]]
    overall: dict[str, float | None]
    overall_std: dict[str, float | None]
    totals: dict[str, float]
    clips: int
    trials: int

    def to_json(self) -> dict[str, Any]:
        return {
            "per_clip": self.per_clip,
            "overall": self.overall,
            "overall_std": self.overall_std,
            "totals": self.totals,
            "clips": self.clips,
            "trials": self.trials,
        }


def longest_chain(calls: Sequence[Mapping[str, Any]]) -> int:
    """The most calls of one clip-trial that had to wait for one another (module docstring)."""
    per_minimum: Counter[int] = Counter()
    in_one_chain = 0
    for call in calls:
        minimum = int(call.get("minimum", -1))
        if call.get("role") in _PER_MINIMUM_ROLES and minimum >= 0:
            per_minimum[minimum] += 1
        else:
            in_one_chain += 1  # T-PIVOT's grids, GreedyVLM's call, EgoLoc's checks after pairing
    return max(per_minimum.values(), default=0) + in_one_chain


def _usage_figures(record: Mapping[str, Any]) -> dict[str, float]:
    usage = record.get("usage") or {}
    calls = usage.get("calls")
    if calls is None:
        calls = len(record.get("calls") or [])
    return {
        "calls": float(calls),
        "chain_calls": float(longest_chain(record.get("calls") or [])),
        "requests": float(usage.get("requests", 0) or 0),
        "prompt_tokens": float(usage.get("prompt_tokens", 0) or 0),
        "completion_tokens": float(usage.get("completion_tokens", 0) or 0),
        "usd": float(usage.get("usd", 0.0) or 0.0),
        "wall_s": float(usage.get("wall_s", 0.0) or 0.0),
    }


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _std(values: list[float]) -> float | None:
    if not values:
        return None
    mean = sum(values) / len(values)
    return math.sqrt(sum((v - mean) ** 2 for v in values) / len(values))


def run_efficiency(
    records: Iterable[Mapping[str, Any]], true_events: Mapping[str, int] | None = None
) -> Efficiency:
    """Efficiency of the latest record of every (clip, trial).

    true_events: {clip: number of true contacts plus separations}; clips outside it still count in
    every figure but calls_per_event.
    """
    latest: dict[tuple[str, int], Mapping[str, Any]] = {}
    for record in records:
        latest[(str(record["clip"]), int(record["trial"]))] = record
    by_trial: dict[int, dict[str, dict[str, float]]] = defaultdict(dict)
    for (clip, trial), record in latest.items():
        by_trial[trial][clip] = _usage_figures(record)
    raw_keys = [k for k in EFFICIENCY_KEYS if k != "calls_per_event"]

    per_trial: dict[int, dict[str, float | None]] = {}
    for trial, clips in by_trial.items():
        row: dict[str, float | None] = {
            key: _mean([f[key] for f in clips.values()]) for key in raw_keys
        }
        events = calls = 0.0
        if true_events is not None:
            for clip, figures in clips.items():
                if true_events.get(clip):
                    events += true_events[clip]
                    calls += figures["calls"]
        row["calls_per_event"] = calls / events if events else None
        per_trial[trial] = row

    per_clip: dict[str, dict[str, float | None]] = {}
    for clip in sorted({clip for clip, _ in latest}):
        figures = [by_trial[t][clip] for t in by_trial if clip in by_trial[t]]
        row = {key: _mean([f[key] for f in figures]) for key in raw_keys}
        n_events = (true_events or {}).get(clip)
        row["calls_per_event"] = row["calls"] / n_events if n_events and row["calls"] else None
        if n_events and row["calls"] == 0:
            row["calls_per_event"] = 0.0
        per_clip[clip] = row

    def over_trials(key: str, reduce) -> float | None:
        return reduce([v for r in per_trial.values() if (v := r[key]) is not None])

    totals = {
        key: sum(f[key] for clips in by_trial.values() for f in clips.values()) for key in raw_keys
    }
    return Efficiency(
        per_clip=per_clip,
        overall={key: over_trials(key, _mean) for key in EFFICIENCY_KEYS},
        overall_std={key: over_trials(key, _std) for key in EFFICIENCY_KEYS},
        totals=totals,
        clips=len(per_clip),
        trials=len(per_trial),
    )
