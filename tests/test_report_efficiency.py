"""Efficiency figures from results lines: calls, calls per true event, calls in series, tokens,
cost, time."""

import pytest

from egoloc_jax.evaluation.efficiency import longest_chain, run_efficiency


def line(clip: str, trial: int, calls: int, tokens: int, usd: float, wall: float) -> dict:
    return {
        "clip": clip,
        "trial": trial,
        "calls": [{}] * calls,
        "usage": {
            "calls": calls,
            "requests": calls,
            "prompt_tokens": tokens,
            "completion_tokens": 10 * calls,
            "usd": usd,
            "wall_s": wall,
        },
    }


def test_means_per_clip_and_over_trials() -> None:
    records = [
        line("a", 0, 4, 400, 0.04, 1.0),
        line("b", 0, 8, 800, 0.08, 3.0),
        line("a", 1, 6, 600, 0.06, 2.0),
        line("b", 1, 2, 200, 0.02, 1.0),
        line("a", 1, 2, 200, 0.02, 2.0),  # a rerun of (a, 1): the latest line counts
    ]
    eff = run_efficiency(records, {"a": 2, "b": 1})
    assert eff.clips == 2 and eff.trials == 2
    assert eff.per_clip["a"]["calls"] == pytest.approx(3.0)
    assert eff.per_clip["a"]["calls_per_event"] == pytest.approx(1.5)
    assert eff.per_clip["b"]["prompt_tokens"] == pytest.approx(500.0)
    # trial 0: (4 + 8) / 2 = 6 calls per clip, 12 calls / 3 events; trial 1: 2 per clip, 4 / 3
    assert eff.overall["calls"] == pytest.approx(4.0)
    assert eff.overall_std["calls"] == pytest.approx(2.0)
    assert eff.overall["calls_per_event"] == pytest.approx((12 / 3 + 4 / 3) / 2)
    assert eff.overall["usd"] == pytest.approx((0.06 + 0.02) / 2)
    assert eff.totals["calls"] == 16
    assert eff.to_json()["per_clip"]["b"]["wall_s"] == pytest.approx(2.0)


def test_without_truth_calls_per_event_is_none() -> None:
    eff = run_efficiency([line("a", 0, 3, 30, 0.0, 0.5)])
    assert eff.overall["calls_per_event"] is None
    assert eff.per_clip["a"]["calls_per_event"] is None
    assert eff.overall["calls"] == 3


def call(role: str, minimum: int) -> dict:
    return {"role": role, "minimum": minimum}


def test_egoloc_chain_is_the_longest_minimum_plus_the_checks_after_pairing() -> None:
    calls = (
        [call("discriminator", 0), call("localizer", 0), call("checker", 0)]
        + [call("discriminator", 1)] * 5  # an event-less minimum: five "neither"
        + [call("discriminator", 2), call("localizer", 2), call("checker", 2)]
        + [call("checker", -1)]  # a doubled event, decided after every minimum answered
    )
    assert longest_chain(calls) == 6
    assert longest_chain([]) == 0


def test_tpivot_and_greedy_chains_are_all_their_calls() -> None:
    # T-PIVOT numbers its grids as "minimum", but each one waits for the answer before it.
    grids = [call("tpivot_contact", i) for i in (0, 1, 2, 3)]
    grids += [call("tpivot_separation", i) for i in (0, 1, 2)]
    assert longest_chain(grids) == 7
    assert longest_chain([call("greedy", 0)]) == 1


def test_calls_in_series_is_a_figure_of_every_clip_and_of_the_run() -> None:
    egoloc = [call("discriminator", 0)] * 3 + [call("discriminator", 1)] * 5 + [call("checker", -1)]
    records = [
        {"clip": "a", "trial": 0, "calls": egoloc, "usage": {"calls": 9}},
        {"clip": "b", "trial": 0, "calls": [call("greedy", 0)], "usage": {"calls": 1}},
    ]
    eff = run_efficiency(records)
    assert eff.per_clip["a"]["chain_calls"] == 6 and eff.per_clip["b"]["chain_calls"] == 1
    assert eff.overall["chain_calls"] == pytest.approx(3.5)
