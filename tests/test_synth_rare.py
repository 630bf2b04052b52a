"""Rare cases occur at their documented rates and are flagged from the ground truth."""

import numpy as np
import pytest

from egoloc_jax.synth import RARE_CASE_PROBABILITY, clip_rng, generate_clip
from egoloc_jax.synth.plan import draw_rare_case

SIZE = (96, 64)


def test_rare_cases_are_drawn_at_their_documented_rates():
    rng = np.random.default_rng(0)
    n = 20000
    draws = [draw_rare_case(rng, "desktil") for _ in range(n)]
    for name, p in RARE_CASE_PROBABILITY.items():
        rate = sum(d == name for d in draws) / n
        assert abs(rate - p) < 4 * np.sqrt(p * (1 - p) / n) + 1e-3, name
    assert all(draw_rare_case(rng, "manitil") != "monotonic_speed" for _ in range(2000))


def test_a_corpus_holds_every_rare_case():
    seen = {draw_rare_case(clip_rng(1, "desktil", i), "desktil") for i in range(400)}
    assert set(RARE_CASE_PROBABILITY) <= seen


def _speed(gt, fps):
    v = np.linalg.norm(np.diff(gt.wrist_global, axis=0), axis=1) * fps
    return np.append(v, v[-1])


def test_monotonic_speed_has_no_minimum_yet_real_events():
    clip, gt = generate_clip("desktil", 0, 5, size=SIZE, rare="monotonic_speed")
    v = _speed(gt, clip.meta.fps)
    assert (np.diff(v[:-1]) > 0).all()
    assert gt.info["rare"]["monotonic_speed"] and gt.info["rare_case_drawn"] == "monotonic_speed"
    assert all(o["offset"] is None for o in gt.info["speed_minimum_offsets"])
    c, s = clip.annotations.contact[0], clip.annotations.separation[0]
    assert 0 < c < s < clip.meta.num_frames


def test_ordinary_clips_slow_down_near_each_event_a_few_frames_away():
    _, gt = generate_clip("desktil", 1, 5, size=SIZE, rare=None)
    assert not gt.info["rare"]["monotonic_speed"]
    for o in gt.info["speed_minimum_offsets"]:
        assert o["offset"] is not None and abs(o["offset"]) <= 4


@pytest.mark.parametrize("preset", ["desktil", "manitil"])
def test_hand_leaving_the_frame_is_flagged_and_nulled(preset):
    clip, gt = generate_clip(
        preset,
        0,
        6,
        size=SIZE,
        rare="hand_leaves_frame",
        task_kind="drawer" if preset == "manitil" else None,
    )
    gone = [h for h in clip.hands if h.bbox is None]
    assert gone and all(h.wrist is None and h.score == 0.0 for h in gone)
    assert gt.info["rare"]["hand_leaves_frame"]


def test_hand_partly_out_of_view_is_flagged():
    clip, gt = generate_clip("desktil", 0, 8, size=SIZE, rare="hand_partly_out_of_view")
    w, h = clip.meta.width, clip.meta.height
    clipped = [
        hf
        for hf in clip.hands
        if hf.bbox is not None
        and (hf.bbox[0] <= 0 or hf.bbox[1] <= 0 or hf.bbox[2] >= w - 1 or hf.bbox[3] >= h - 1)
    ]
    assert clipped and gt.info["rare"]["hand_partly_out_of_view"]
