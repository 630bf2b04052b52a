"""Metric cases computed by hand (issue: perfect, off-by-k, missing, extra, several, empty)."""

import pytest

from egoloc_jax.evaluation.metrics import score_clip


def score(pc, ps, seg, gc, gs, n=40):
    return score_clip(
        pred_contact=pc,
        pred_separation=ps,
        pred_segments=seg,
        gt_contact=gc,
        gt_separation=gs,
        num_frames=n,
    ).values


def test_perfect_prediction() -> None:
    v = score([10], [20], [[10, 20]], [10], [20])
    assert v == {
        "SR@1": 1.0, "SR@3": 1.0, "SR@5": 1.0, "MAE": 0.0, "miss_rate": 0.0,
        "extra_rate": 0.0, "MoF": 1.0, "IoU": 1.0,
    }  # fmt: skip


def test_off_by_k() -> None:
    # contact 2 late, separation 4 early: errors 2 and 4.
    v = score([12], [16], [[12, 16]], [10], [20])
    assert v["SR@1"] == 0.0 and v["SR@3"] == 0.5 and v["SR@5"] == 1.0
    assert v["MAE"] == 3.0
    assert v["MoF"] == pytest.approx(4 / 10)  # frames 12..15 of 10..19
    assert v["IoU"] == pytest.approx(4 / 10)


def test_missing_prediction_costs_the_worst_error() -> None:
    # No separation predicted: the miss costs max(20, 40 - 1 - 20) = 20; the segment runs to the end.
    v = score([10], [], [[10, 40]], [10], [20])
    assert v["SR@5"] == 0.5
    assert v["MAE"] == pytest.approx((0 + 20) / 2)
    assert v["miss_rate"] == 0.5
    assert v["MoF"] == 1.0
    assert v["IoU"] == pytest.approx(10 / 30)


def test_no_prediction_at_all_keeps_the_clip() -> None:
    v = score([], [], [], [10], [20])
    assert v["SR@5"] == 0.0 and v["miss_rate"] == 1.0
    assert v["MAE"] == pytest.approx((29 + 20) / 2)
    assert v["MoF"] == 0.0 and v["IoU"] == 0.0 and v["extra_rate"] == 0.0


def test_extra_predictions() -> None:
    v = score([10, 30], [20], [[10, 20], [30, 40]], [10], [20])
    assert v["SR@1"] == 1.0 and v["MAE"] == 0.0
    assert v["extra_rate"] == pytest.approx(1 / 3)
    assert v["MoF"] == 1.0
    assert v["IoU"] == pytest.approx(10 / 20)


def test_several_events_match_one_to_one() -> None:
    # Hungarian: predictions 11 and 49 go to 10 and 50 (not both to the nearest one).
    v = score([11, 49], [21, 61], [[11, 21], [49, 61]], [10, 50], [20, 60], n=80)
    assert v["SR@1"] == 1.0
    assert v["MAE"] == 1.0
    assert v["MoF"] == pytest.approx((9 + 10) / 20)


def test_empty_ground_truth() -> None:
    quiet = score([], [], [], [], [])
    assert quiet["SR@5"] is None and quiet["MAE"] is None
    assert quiet["MoF"] == 1.0 and quiet["IoU"] == 1.0 and quiet["extra_rate"] == 0.0
    noisy = score([5], [9], [[5, 9]], [], [])
    assert noisy["extra_rate"] == 1.0 and noisy["IoU"] == 0.0


def test_corpus_average_over_clips_then_mean_and_std_over_trials() -> None:
    from egoloc_jax.evaluation.aggregate import GroundTruth, score_results
    from egoloc_jax.io.types import Annotations

    truth = {
        "a": GroundTruth(Annotations((10,), (20,)), 40),
        "b": GroundTruth(Annotations((5,), (15,)), 40),
    }

    def rec(clip, trial, c, s, status="ok"):
        return {"clip": clip, "trial": trial, "status": status, "contact": c, "separation": s,
                "segments": [[c[0], s[0]]] if c and s else []}  # fmt: skip

    records = [
        rec("a", 0, [10], [20]),
        rec("b", 0, [5], [15]),
        rec("a", 1, [10], [20]),
        rec("b", 1, [], [], status="failed"),
    ]
    result = score_results(records, truth)
    assert result.per_trial[0]["SR@5"] == 1.0
    assert result.per_trial[1]["SR@5"] == 0.5  # the failed clip scores as no prediction
    assert result.overall["SR@5"] == pytest.approx(0.75)
    assert result.overall_std["SR@5"] == pytest.approx(0.25)
    assert result.per_clip["b"]["SR@5"] == pytest.approx(0.5)
    assert result.failed == 1 and result.missing == 0
