"""The paper's table layouts, on small hand-made figures."""

import pytest

from egoloc_jax.evaluation.tables import (
    MAIN_VARIANT,
    SIMULATED_VLM_NOTE,
    Figures,
    build_tables,
    format_table,
    sweep_key,
    variants_for_tables,
)

CORPORA = {
    "desktil": "synthetic DeskTIL-like corpus (6 clips)",
    "manitil": "synthetic ManiTIL-like corpus (2 clips)",
}


def figs(sr5: float, mae: float, *, std: float = 0.01, calls: float = 10.0) -> Figures:
    means = {
        "SR@1": sr5 / 2,
        "SR@3": sr5 * 0.8,
        "SR@5": sr5,
        "MAE": mae,
        "MoF": sr5,
        "IoU": sr5 - 0.1,
    }
    stds = {k: std for k in means}
    return Figures(
        means,
        stds,
        {
            "calls": calls,
            "calls_per_event": calls / 2,
            "prompt_tokens": 900.0,
            "usd": 0.01,
            "wall_s": 1.0,
        },
        6,
        3,
    )


def rows_of(table, block=0):
    return {row.key: row for row in table.blocks[block].rows}


def test_table1_order_marks_and_missing_rows() -> None:
    figures = {
        "desktil": {
            "egoloc-nadj2": figs(0.9, 1.0),
            "egoloc-nadj3": figs(0.8, 2.0),
            "egoloc-nadj4": figs(0.7, 3.0),
            "threshold": figs(0.5, 5.0),
            "greedy": "not available: MethodConfig has no strategy",
        },
        "manitil": {"egoloc-nadj2": figs(0.6, 4.0), "egoloc-nadj3": figs(0.6, 4.5)},
    }
    (table,) = build_tables(figures, corpora=CORPORA, which=["1"])
    desk = [row.key for row in table.blocks[0].rows]
    assert desk == [
        "threshold",
        "greedy",
        "tpivot-nadj2",
        "tpivot-nadj3",
        "tpivot-nadj4",
        "egoloc-nadj2",
        "egoloc-nadj3",
        "egoloc-nadj4",
    ]
    mani = [row.key for row in table.blocks[1].rows]
    assert not any(
        k.startswith("tpivot") for k in mani
    )  # T-PIVOT is not on ManiTIL, as in the paper
    rows = rows_of(table)
    sr5 = 2  # column index of SR@5
    mae = 3
    assert rows["egoloc-nadj2"].cells[sr5].mark == "best"
    assert rows["egoloc-nadj3"].cells[sr5].mark == "second"
    assert rows["threshold"].cells[sr5].mark is None
    assert rows["egoloc-nadj2"].cells[mae].mark == "best"  # MAE: lower is better
    assert rows["egoloc-nadj3"].cells[mae].mark == "second"
    assert rows["greedy"].note.startswith("not available")
    assert "not available" in rows["greedy"].lead[0]
    assert rows["tpivot-nadj2"].note == "not run"
    # ManiTIL: a tie shares the best mark and nobody is second
    mani_rows = rows_of(table, 1)
    assert (
        mani_rows["egoloc-nadj2"].cells[sr5].mark
        == mani_rows["egoloc-nadj3"].cells[sr5].mark
        == "best"
    )
    assert "±" in rows["egoloc-nadj2"].cells[sr5].text

    md = table.to_markdown()
    assert SIMULATED_VLM_NOTE in md and CORPORA["desktil"] in md and CORPORA["manitil"] in md
    assert "**0.900±0.010**" in md and "_0.800±0.010_" in md
    assert "| **DeskTIL-like** |" in md and "| **ManiTIL-like** |" in md
    text = table.to_text()
    assert "0.900±0.010 *" in text and "0.800±0.010 +" in text
    assert "[ManiTIL-like]" in text
    assert "Best marked *, second marked +." in text and "**bold**" not in text


def test_ablation_tables_state_their_corpus_and_columns() -> None:
    figures = {
        "desktil": {
            MAIN_VARIANT: figs(0.9, 1.0, std=0.02),
            "egoloc-fb-none": figs(0.8, 2.0, std=0.05),
            "egoloc-fb-check": figs(0.85, 1.5, std=0.01),
            "egoloc-sass2d": figs(0.7, 3.0),
            "greedy": figs(0.6, 3.0, std=0.03),
        }
    }
    t2, t3, t4, t5 = build_tables(figures, corpora=CORPORA, which=["2", "3", "4", "5"])
    for table in (t2, t3, t5):
        assert "EgoPAT3D-DT" in table.caption and "DeskTIL-like" in table.caption
    assert all(SIMULATED_VLM_NOTE in t.caption for t in (t2, t3, t4, t5))
    assert [r.lead[0] for r in t2.blocks[0].rows][2] == "w/ SASS-3D"
    assert rows_of(t2)["egoloc-random"].note == "not run"
    assert [c.key for c in t2.columns] == ["SR@5", "MAE", "MoF", "IoU"]
    assert t4.lead_headers == ("Visual cue assessment", "In-context learning")
    assert [r.lead for r in t4.blocks[0].rows] == [("✗", "✗"), ("✓", "✗"), ("✓", "✓")]
    # Table 5 shows standard deviations, lower is better
    rows = rows_of(t5)
    assert rows["egoloc-fb-check"].note == "not run" if "egoloc-fb-check" in rows else True
    assert rows["egoloc-nadj2"].cells[0].text == "0.020"
    assert rows["egoloc-nadj2"].cells[0].mark == "best"
    assert rows["greedy"].cells[0].mark == "second"
    assert "†" in t5.to_markdown() and "standard deviation" in t5.footnote


def test_efficiency_and_sweep_tables() -> None:
    figures = {
        "desktil": {
            MAIN_VARIANT: figs(0.9, 1.0, calls=8.0),
            "threshold": figs(0.5, 5.0, calls=0.0),
            sweep_key(0.0, 1.0): figs(1.0, 0.0),
            sweep_key(2.0, 1.0): figs(0.5, 4.0),
        }
    }
    eff, sweep = build_tables(
        figures, corpora=CORPORA, which=["efficiency", "sweep"], sweep_scales=(0, 1, 2)
    )
    rows = rows_of(eff)
    assert rows["threshold"].cells[0].text == "0.0" and rows["threshold"].cells[0].mark == "best"
    assert "GPT-4o would bill" in eff.caption
    assert [r.lead[0] for r in sweep.blocks[0].rows] == ["0", "1", "2"]
    assert [r.key for r in sweep.blocks[0].rows] == [
        "egoloc-nadj2@err0",
        MAIN_VARIANT,
        "egoloc-nadj2@err2",
    ]
    assert sweep.blocks[0].rows[0].cells[2].mark == "best"
    payload = sweep.to_json()
    assert payload["blocks"][0]["rows"][0]["cells"][2]["mark"] == "best"


def test_variants_for_tables_in_row_order_without_duplicates() -> None:
    need = variants_for_tables(
        ["1", "4", "sweep"], ["desktil", "manitil"], sweep_scales=(0, 1), main_scale=1
    )
    assert need["desktil"][:2] == ["threshold", "greedy"]
    assert need["desktil"].count(MAIN_VARIANT) == 1
    assert need["desktil"][-3:] == ["egoloc-fb-none", "egoloc-fb-check", "egoloc-nadj2@err0"]
    assert "tpivot-nadj2" not in need["manitil"]
    assert variants_for_tables(["2"], ["desktil"])["desktil"] == [
        "egoloc-random",
        "egoloc-sass2d",
        MAIN_VARIANT,
    ]
    with pytest.raises(ValueError, match="unknown table"):
        variants_for_tables(["9"], ["desktil"])


def test_format_table_still_works() -> None:
    text = format_table("t", [("EgoLoc", {"SR@5": 0.5}, {"SR@5": 0.1})], note="n", with_std=True)
    assert "0.500±0.100" in text and text.endswith("n")


def test_a_zero_spread_over_trials_is_shown_and_one_trial_has_none() -> None:
    def row_text(trials: int, std: float) -> str:
        base = figs(0.8, 2.0, std=std)
        entry = Figures(base.means, base.stds, base.efficiency, clips=6, trials=trials)
        (table,) = build_tables({"desktil": {MAIN_VARIANT: entry}}, corpora=CORPORA, which=["2"])
        return rows_of(table)[MAIN_VARIANT].cells[0].text

    assert row_text(5, 0.0) == "0.800±0.000"  # deterministic over 5 trials: shown, not hidden
    assert row_text(5, 1e-17) == "0.800±0.000"  # float noise reads the same
    assert row_text(1, 0.0) == "0.800"  # one trial: no spread to show
