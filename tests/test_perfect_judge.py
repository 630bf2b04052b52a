"""The perfect judge: answers from true in-contact flags, and EgoLoc's logic run with it."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from egoloc_jax.evaluation.perfect_judge import PerfectJudge, in_contact_flags
from egoloc_jax.io.types import Annotations
from egoloc_jax.pipeline.config import MethodConfig
from egoloc_jax.pipeline.localize import AnchorPool, localize_minima
from egoloc_jax.synth import write_corpus
from egoloc_jax.visual.window import window_frames

ROOT = Path(__file__).resolve().parents[1]


def judge_for(contact, separation, num_frames=30) -> PerfectJudge:
    return PerfectJudge(
        in_contact_flags(Annotations(tuple(contact), tuple(separation)), num_frames)
    )


def test_flags_hold_contact_frames_and_not_the_separation_frame() -> None:
    flags = in_contact_flags(Annotations((5, 20), (9, 25)), 30)
    assert np.flatnonzero(flags).tolist() == [5, 6, 7, 8, 20, 21, 22, 23, 24]
    # A clip that starts in contact: the first separation closes a segment from frame 0.
    assert np.flatnonzero(in_contact_flags(Annotations((), (3,)), 6)).tolist() == [0, 1, 2]


async def test_discriminator_compares_the_window_boundaries() -> None:
    judge = judge_for([10], [20])
    answers = {}
    for anchor in (5, 9, 10, 11, 15, 19, 20, 25):
        answers[anchor], _ = await judge.discriminate(
            minimum=0, anchor=anchor, window=window_frames(anchor, 2, 30)
        )
    # N_adj=2: frames anchor-1 .. anchor+2; contact at 10 is straddled by anchors 8..10.
    assert answers == {
        5: "neither",
        9: "contact",
        10: "contact",
        11: "neither",
        15: "neither",
        19: "separation",
        20: "separation",
        25: "neither",
    }


async def test_localizer_picks_the_first_changed_tile_and_skips_the_rejected_one() -> None:
    judge = judge_for([10], [20])
    window = window_frames(9, 2, 30)  # frames 8, 9, 10, 11
    tile, exchange = await judge.localize(
        minimum=0, anchor=9, window=window, transition="contact", round_index=1, rejected_tile=None
    )
    assert (tile, window.tile_frame(tile), exchange.role) == (3, 10, "localizer")
    tile, exchange = await judge.localize(
        minimum=0, anchor=9, window=window, transition="contact", round_index=2, rejected_tile=3
    )
    assert (tile, exchange.role) == (4, "localizer_round2")  # first tile in contact, not tile 3
    window = window_frames(20, 2, 30)  # 19, 20, 21, 22
    tile, _ = await judge.localize(
        minimum=1,
        anchor=20,
        window=window,
        transition="separation",
        round_index=1,
        rejected_tile=None,
    )
    assert window.tile_frame(tile) == 20


async def test_checker_accepts_frames_in_the_target_state_only() -> None:
    judge = judge_for([10], [20])
    said = {}
    for frame, transition in (
        (10, "contact"),
        (9, "contact"),
        (20, "separation"),
        (19, "separation"),
    ):
        said[(frame, transition)], exchange = await judge.check(
            minimum=0, anchor=frame, frame=frame, transition=transition
        )
        assert exchange.answer["answer"] == ("yes" if said[(frame, transition)] else "no")
    assert said == {
        (10, "contact"): True,
        (9, "contact"): False,
        (20, "separation"): True,
        (19, "separation"): False,
    }


async def test_the_state_machine_with_a_perfect_judge_finds_straddled_events_exactly() -> None:
    judge = judge_for([10], [20])
    pools = [
        AnchorPool(frames=(5, 6, 9), weights=(0.5, 0.3, 0.2)),  # only anchor 9 straddles
        AnchorPool(frames=(19, 20), weights=(0.5, 0.5)),
        AnchorPool(frames=(26, 27), weights=(0.5, 0.5)),  # nothing happens there
    ]

    def heaviest(m, attempt, weights, available):
        return int(np.flatnonzero(available)[np.argmax(weights[available])])

    found = await localize_minima(
        pools, judge, heaviest, num_frames=30, fps=5.0, config=MethodConfig()
    )
    assert found.timeline.segments == ((10, 20),)
    assert [c.answer["answer"] for c in found.calls if c.role == "discriminator"] == [
        "neither",
        "neither",
        "contact",
        "separation",
        "neither",
        "neither",
    ]


def test_benchmark_runs_the_method_with_a_perfect_judge_on_a_corpus(tmp_path: Path) -> None:
    corpus = tmp_path / "corpus"
    write_corpus(
        corpus, preset="desktil", clips=2, seed=5, size=(212, 120), workers=1, progress=False
    )
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.perfect_judge", str(corpus), "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert "perfect judge" in done.stdout
    lines = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert sorted(line["clip"] for line in lines) == ["desktil_00000", "desktil_00001"]
    for line in lines:
        truth = json.loads((corpus / line["clip"] / "annotations.json").read_text())
        # Every transition it reports is a true one: a perfect judge never invents an event.
        assert set(line["contact"]) <= set(truth["contact"])
        assert set(line["separation"]) <= set(truth["separation"])
        assert all(c["usage"] == {} for c in line["calls"])
    figures = json.loads((out / "eval.json").read_text())
    assert set(figures["per_clip"]) == {"desktil_00000", "desktil_00001"}
    assert 0.0 <= figures["overall"]["SR@5"] <= 1.0
