"""benchmarks/sim_perception.py on a tiny synthetic corpus: counts that add up, and bad input."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from egoloc_jax.synth import write_corpus

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks import sim_perception  # noqa: E402


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("simperc") / "corpus"
    write_corpus(
        path, preset="desktil", clips=2, seed=5, size=(212, 120), workers=1, progress=False
    )
    return path


def measure(corpus: Path, *, stride: int, plain_change: bool = False) -> dict:
    return sim_perception.measure(
        corpus,
        clips=2,
        stride=stride,
        n_adj=2,
        params=sim_perception.PerceptionParams(),
        plain_change=plain_change,
    )


def test_counts_cover_every_window_and_picture(corpus: Path) -> None:
    figures = measure(corpus, stride=3)
    assert figures["clips"] == 2
    windows = sum(figures["confusion"].values())
    crops = figures["pictures"]["discriminator_crop"]
    frames = figures["pictures"]["checker_frame"]
    assert crops["total"] == 2 * windows and frames["total"] == windows
    for row in (crops, frames):
        assert row["apart"] + row["contact"] == row["total"]
        assert 0 <= row["right"] <= row["total"]
        assert row["apart_read_contact"] <= row["apart"]
        assert row["contact_read_apart"] <= row["contact"]
    # Every clip holds one contact and one separation, so both kinds appear among the windows.
    truths = {truth for truth, _ in figures["confusion"]}
    assert {"contact", "separation", "neither"} <= truths
    assert "simulated VLM" in sim_perception.report(figures)


def test_telling_objects_apart_only_turns_neither_into_a_transition(corpus: Path) -> None:
    plain = measure(corpus, stride=1, plain_change=True)["confusion"]
    told = measure(corpus, stride=1)["confusion"]
    assert sum(plain.values()) == sum(told.values())
    for truth in sim_perception.KINDS:
        # The object rule only reads pairs that are in contact in both crops, which the plain
        # rule always calls neither: no verdict moves between contact and separation.
        assert told[(truth, "neither")] <= plain[(truth, "neither")]
        for kind in ("contact", "separation"):
            assert told[(truth, kind)] >= plain[(truth, kind)]


def test_bad_param_is_refused() -> None:
    with pytest.raises(SystemExit, match="PerceptionParams"):
        sim_perception._parse_params(["no_such_field=1"])
    assert sim_perception._parse_params(["bridge_min_scale=0.5"]).bridge_min_scale == 0.5
