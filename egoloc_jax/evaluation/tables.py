"""Tables: the one-run table of `egoloc eval` (format_table), and the paper's layouts.

`build_tables` lays out the paper's Tables 1-5, an efficiency table and an error-rate sweep from
figures per (dataset, method variant), as Markdown (best in bold, second in italics) or plain text
(best *, second +). Every caption says its figures come from the simulated VLM and which synthetic
corpus they were measured on.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "ALL_TABLES",
    "DEFAULT_SWEEP_SCALES",
    "MAIN_VARIANT",
    "SIMULATED_VLM_NOTE",
    "Figures",
    "PaperTable",
    "build_tables",
    "format_table",
    "single_run_table",
    "sweep_key",
    "variants_for_tables",
]

SIMULATED_VLM_NOTE = (
    "Figures obtained with the simulated VLM: they measure the pipeline, not GPT-4o."
)

COLUMNS: tuple[tuple[str, str], ...] = (
    ("SR@1", "SR(γ=1)↑"),
    ("SR@3", "SR(γ=3)↑"),
    ("SR@5", "SR(γ=5)↑"),
    ("MAE", "MAE↓"),
    ("MoF", "MoF↑"),
    ("IoU", "IoU↑"),
    ("miss_rate", "miss"),
    ("extra_rate", "extra"),
)


def _cell(mean: float | None, std: float | None, with_std: bool) -> str:
    if mean is None:
        return "n/a"
    if with_std and std is not None and std > 0:
        return f"{mean:.3f}±{std:.3f}"
    return f"{mean:.3f}"


def format_table(
    title: str,
    rows: Sequence[tuple[str, Mapping[str, float | None], Mapping[str, float | None]]],
    *,
    note: str | None = None,
    with_std: bool = False,
) -> str:
    """A plain-text table: one row per approach, given as (name, means, stds)."""
    header = ["Approach", *[label for _, label in COLUMNS]]
    body = [
        [name, *[_cell(means.get(key), stds.get(key), with_std) for key, _ in COLUMNS]]
        for name, means, stds in rows
    ]
    widths = [max(len(r[i]) for r in [header, *body]) for i in range(len(header))]
    line = "-+-".join("-" * w for w in widths)
    render = lambda r: " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True))  # noqa: E731
    out = [title, render(header), line, *[render(r) for r in body]]
    if note:
        out.append(note)
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------
# The paper's table layouts (Tables 1-5), an efficiency table and an error-rate sweep.
#
# A table is built from `Figures` per (dataset, variant key); the variant keys name method
# variants (egoloc_jax.report.variants maps them to MethodConfig). Rows whose variant could not be
# run carry the reason instead of figures, so nothing is ever faked.
# ---------------------------------------------------------------------------------------------

PAPER_DATASETS: tuple[tuple[str, str], ...] = (
    ("desktil", "DeskTIL-like"),
    ("manitil", "ManiTIL-like"),
)
MAIN_VARIANT = "egoloc-nadj2"
DEFAULT_SWEEP_SCALES: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0)
ALL_TABLES: tuple[str, ...] = ("1", "2", "3", "4", "5", "efficiency", "sweep")

TABLE1_ROWS: tuple[tuple[str, str], ...] = (
    ("threshold", "Threshold"),
    ("greedy", "GreedyVLM"),
    ("tpivot-nadj2", "T-PIVOT (N_adj=2)"),
    ("tpivot-nadj3", "T-PIVOT (N_adj=3)"),
    ("tpivot-nadj4", "T-PIVOT (N_adj=4)"),
    ("egoloc-nadj2", "Ours (N_adj=2)"),
    ("egoloc-nadj3", "Ours (N_adj=3)"),
    ("egoloc-nadj4", "Ours (N_adj=4)"),
)
NOT_ON_MANITIL: frozenset[str] = frozenset({"tpivot-nadj2", "tpivot-nadj3", "tpivot-nadj4"})
TABLE2_ROWS = (
    ("egoloc-random", "w/o SASS"),
    ("egoloc-sass2d", "w/ SASS-2D"),
    (MAIN_VARIANT, "w/ SASS-3D"),
)
TABLE3_ROWS = (
    ("egoloc-view-anchor", "Anchor frame"),
    ("egoloc-view-grid", "Grid image"),
    (MAIN_VARIANT, "Boundary frames"),
)
TABLE4_ROWS = (
    ("egoloc-fb-none", ("✗", "✗")),
    ("egoloc-fb-check", ("✓", "✗")),
    (MAIN_VARIANT, ("✓", "✓")),
)
TABLE5_ROWS = (
    ("greedy", "GreedyVLM"),
    ("tpivot-nadj2", "T-PIVOT (N_adj=2)"),
    ("egoloc-fb-none", "Ours (w/o feedback)"),
    (MAIN_VARIANT, "Ours (w/ feedback)"),
)


def sweep_key(scale: float, main_scale: float) -> str:
    """The variant key of the main method at simulated-VLM error scale `scale`."""
    return MAIN_VARIANT if scale == main_scale else f"{MAIN_VARIANT}@err{scale:g}"


@dataclass(frozen=True)
class Figures:
    """One variant on one dataset: metric means and stds over trials, and its efficiency."""

    means: Mapping[str, float | None]
    stds: Mapping[str, float | None]
    efficiency: Mapping[str, float | None] = field(default_factory=dict)
    clips: int = 0
    trials: int = 0


@dataclass(frozen=True)
class Column:
    key: str
    label: str
    better: str | None  # "high", "low", or None (not ranked)
    source: str = "means"  # "means", "stds" or "efficiency"
    digits: int = 3


@dataclass
class Cell:
    text: str
    value: float | None = None
    mark: str | None = None  # "best" or "second"


@dataclass
class Row:
    lead: tuple[str, ...]
    cells: list[Cell]
    key: str = ""
    note: str | None = None  # why a row has no figures


@dataclass
class Block:
    title: str | None
    rows: list[Row]


@dataclass
class PaperTable:
    id: str
    title: str
    caption: str
    lead_headers: tuple[str, ...]
    columns: tuple[Column, ...]
    blocks: list[Block]
    footnote: str | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "title": self.title,
            "caption": self.caption,
            "footnote": self.footnote,
            "lead_headers": list(self.lead_headers),
            "columns": [c.__dict__ for c in self.columns],
            "blocks": [
                {
                    "title": b.title,
                    "rows": [
                        {
                            "key": r.key,
                            "lead": list(r.lead),
                            "note": r.note,
                            "cells": [c.__dict__ for c in r.cells],
                        }
                        for r in b.rows
                    ],
                }
                for b in self.blocks
            ],
        }

    def headers(self) -> list[str]:
        return [*self.lead_headers, *(c.label for c in self.columns)]

    def to_markdown(self) -> str:
        """Markdown; best in bold, second in italics."""
        headers = self.headers()
        out = [f"**{self.title}.** {self.caption}", ""]
        out.append("| " + " | ".join(headers) + " |")
        out.append(
            "|" + "|".join([":--"] * len(self.lead_headers) + ["--:"] * len(self.columns)) + "|"
        )
        for block in self.blocks:
            if block.title:
                out.append(f"| **{block.title}** |" + " |" * (len(headers) - 1))
            for row in block.rows:
                cells = [_md_cell(c) for c in row.cells]
                out.append("| " + " | ".join([*row.lead, *cells]) + " |")
        if self.footnote:
            out += ["", self.footnote]
        return "\n".join(out)

    def to_text(self) -> str:
        """Plain text; best marked *, second marked +."""
        headers = self.headers()
        body: list[list[str] | str] = []
        for block in self.blocks:
            if block.title:
                body.append(f"[{block.title}]")
            for row in block.rows:
                body.append([*row.lead, *(_text_cell(c) for c in row.cells)])
        rows = [r for r in body if isinstance(r, list)]
        widths = [max(len(r[i]) for r in [headers, *rows]) for i in range(len(headers))]
        render = lambda r: " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True))  # noqa: E731
        out = [
            f"{self.title}. {self.caption.replace(LEGEND_MD, LEGEND_TEXT)}",
            render(headers),
            "-+-".join("-" * w for w in widths),
        ]
        out += [r if isinstance(r, str) else render(r) for r in body]
        if self.footnote:
            out.append(self.footnote)
        return "\n".join(out)


def _md_cell(cell: Cell) -> str:
    if cell.mark == "best":
        return f"**{cell.text}**"
    if cell.mark == "second":
        return f"_{cell.text}_"
    return cell.text


def _text_cell(cell: Cell) -> str:
    return cell.text + {"best": " *", "second": " +"}.get(cell.mark or "", "")


METRIC_COLUMNS_FULL: tuple[Column, ...] = (
    Column("SR@1", "SR(γ=1)↑", "high"),
    Column("SR@3", "SR(γ=3)↑", "high"),
    Column("SR@5", "SR(γ=5)↑", "high"),
    Column("MAE", "MAE↓", "low"),
    Column("MoF", "MoF↑", "high"),
    Column("IoU", "IoU↑", "high"),
)
METRIC_COLUMNS_SHORT: tuple[Column, ...] = (
    Column("SR@5", "SR(γ=5)↑", "high"),
    Column("MAE", "MAE↓", "low"),
    Column("MoF", "MoF↑", "high"),
    Column("IoU", "IoU↑", "high"),
)
STD_COLUMNS: tuple[Column, ...] = (
    Column("SR@5", "SR†(γ=5)↓", "low", "stds"),
    Column("MAE", "MAE†↓", "low", "stds"),
    Column("MoF", "MoF†↓", "low", "stds"),
    Column("IoU", "IoU†↓", "low", "stds"),
)
EFFICIENCY_COLUMNS: tuple[Column, ...] = (
    Column("calls", "VLM calls/clip↓", "low", "efficiency", 1),
    Column("calls_per_event", "calls/true event↓", "low", "efficiency", 2),
    Column("chain_calls", "calls in series/clip↓", "low", "efficiency", 1),
    Column("prompt_tokens", "image+prompt tokens/clip↓", "low", "efficiency", 0),
    Column("usd", "USD/clip↓", "low", "efficiency", 4),
    Column("wall_s", "wall s/clip↓", "low", "efficiency", 2),
)
LEGEND_MD = "Best in **bold**, second in _italics_."
LEGEND_TEXT = "Best marked *, second marked +."


def _value(figures: Figures, column: Column) -> tuple[float | None, float | None]:
    if column.source == "stds":
        return figures.stds.get(column.key), None
    if column.source == "efficiency":
        return (figures.efficiency or {}).get(column.key), None
    return figures.means.get(column.key), figures.stds.get(column.key)


def _format(value: float | None, std: float | None, digits: int, with_std: bool) -> str:
    if value is None:
        return "n/a"
    text = f"{value:.{digits}f}"
    # A deterministic method over several trials shows ±0.000 too: hiding a zero spread made it
    # look unmeasured next to a float-noise spread printed as ±0.000.
    if with_std and std is not None:
        text += f"±{std:.{digits}f}"
    return text


def _rank(rows: list[Row], columns: Sequence[Column]) -> None:
    """Mark the best and second value of each ranked column (ties share the mark); a column with
    fewer than two figures is not ranked."""
    for index, column in enumerate(columns):
        if column.better is None:
            continue
        present = [r.cells[index] for r in rows if r.cells[index].value is not None]
        if len(present) < 2:
            continue
        values = sorted({c.value for c in present}, reverse=column.better == "high")
        for cell in present:
            if cell.value == values[0]:
                cell.mark = "best"
            elif len(values) > 1 and cell.value == values[1]:
                cell.mark = "second"


def _row(
    key: str,
    lead: tuple[str, ...],
    entry: Figures | str | None,
    columns: Sequence[Column],
    with_std: bool,
) -> Row:
    if not isinstance(entry, Figures):
        reason = entry or "not run"
        return Row(lead, [Cell("—") for _ in columns], key=key, note=reason)
    cells = []
    for column in columns:
        value, std = _value(entry, column)
        rounded = None if value is None else round(value, column.digits)
        # One trial has no spread to show (its std is 0 by construction).
        show_std = with_std and entry.trials != 1
        cells.append(Cell(_format(value, std, column.digits, show_std), rounded))
    return Row(lead, cells, key=key)


def _block(
    title: str | None,
    specs: Sequence[tuple[str, tuple[str, ...]]],
    entries: Mapping[str, Figures | str],
    columns: Sequence[Column],
    with_std: bool,
) -> Block:
    rows = [_row(key, lead, entries.get(key), columns, with_std) for key, lead in specs]
    _rank(rows, columns)
    for row in rows:
        if row.note:
            # the short status only; the reason is listed under the tables
            row.lead = (f"{row.lead[0]} ({row.note.split(':')[0]})", *row.lead[1:])
    return Block(title, rows)


def _table1_blocks(figures, columns, with_std: bool):
    """One block per dataset, in the paper's row order (no T-PIVOT on ManiTIL, as in the paper)."""
    blocks = []
    for dataset, title in PAPER_DATASETS:
        if dataset not in figures:
            continue
        specs = [
            (k, (label,))
            for k, label in TABLE1_ROWS
            if not (dataset == "manitil" and k in NOT_ON_MANITIL)
        ]
        blocks.append(_block(title, specs, figures[dataset], columns, with_std))
    return blocks


def build_tables(
    figures: Mapping[str, Mapping[str, Figures | str]],
    *,
    corpora: Mapping[str, str],
    which: Sequence[str] = ALL_TABLES,
    sweep_scales: Sequence[float] = DEFAULT_SWEEP_SCALES,
    main_scale: float = 1.0,
    with_std: bool = True,
) -> list[PaperTable]:
    """The requested tables from figures[dataset][variant key] (a Figures, or why it is missing).

    corpora: {dataset: a one-line description of its synthetic corpus}, quoted in the captions.
    Tables 2, 3 and 5 are on EgoPAT3D-DT in the paper, which is not available here: they are laid
    out on the DeskTIL-like corpus, and their captions say so.
    """
    desk = figures.get("desktil", {})
    desk_corpus = corpora.get("desktil", "synthetic DeskTIL-like corpus")
    substitute = (
        f"on the {desk_corpus} (the paper uses EgoPAT3D-DT, which is not available here; "
        "the layout is reproduced on synthetic DeskTIL-like data)"
    )
    tables: list[PaperTable] = []
    for table_id in which:
        if table_id == "1":
            blocks = _table1_blocks(figures, METRIC_COLUMNS_FULL, with_std)
            where = "; ".join(corpora[d] for d, _ in PAPER_DATASETS if d in figures)
            tables.append(
                PaperTable(
                    "1",
                    "Table 1",
                    f"Temporal interaction localization, approaches compared on {where}. "
                    "T-PIVOT is not run on ManiTIL-like clips, as in the paper. "
                    f"Mean over trials ± std over trials. {SIMULATED_VLM_NOTE} {LEGEND_MD}",
                    ("Approach",),
                    METRIC_COLUMNS_FULL,
                    blocks,
                )
            )
        elif table_id in ("2", "3"):
            rows = TABLE2_ROWS if table_id == "2" else TABLE3_ROWS
            what = (
                "Ablation of the self-adaptive sampling strategy (SASS), N_adj=2,"
                if table_id == "2"
                else "Ablation of the discriminator's input (interaction attribute identification), N_adj=2,"
            )
            tables.append(
                PaperTable(
                    table_id,
                    f"Table {table_id}",
                    f"{what} {substitute}. {SIMULATED_VLM_NOTE} {LEGEND_MD}",
                    ("Approach",),
                    METRIC_COLUMNS_SHORT,
                    [
                        _block(
                            None,
                            [(k, (lab,)) for k, lab in rows],
                            desk,
                            METRIC_COLUMNS_SHORT,
                            with_std,
                        )
                    ],
                )
            )
        elif table_id == "4":
            tables.append(
                PaperTable(
                    "4",
                    "Table 4",
                    "Ablation of the closed-loop feedback (visual cue assessment by the checker; "
                    f"the rejected frame as an in-context negative example), N_adj=2, on the {desk_corpus} "
                    f"(DeskTIL in the paper). {SIMULATED_VLM_NOTE} {LEGEND_MD}",
                    ("Visual cue assessment", "In-context learning"),
                    METRIC_COLUMNS_SHORT,
                    [_block(None, list(TABLE4_ROWS), desk, METRIC_COLUMNS_SHORT, with_std)],
                )
            )
        elif table_id == "5":
            tables.append(
                PaperTable(
                    "5",
                    "Table 5",
                    f"Inference uncertainty: the standard deviation of each metric over trials, {substitute}. "
                    f"{SIMULATED_VLM_NOTE} {LEGEND_MD}",
                    ("Approach",),
                    STD_COLUMNS,
                    [
                        _block(
                            None, [(k, (lab,)) for k, lab in TABLE5_ROWS], desk, STD_COLUMNS, False
                        )
                    ],
                    footnote="†: standard deviation of the metric over trials.",
                )
            )
        elif table_id == "efficiency":
            blocks = _table1_blocks(figures, EFFICIENCY_COLUMNS, False)
            where = "; ".join(corpora[d] for d, _ in PAPER_DATASETS if d in figures)
            tables.append(
                PaperTable(
                    "efficiency",
                    "Efficiency",
                    f"What each approach spends per clip (mean over trials) on {where}: VLM calls, "
                    "calls per true transition, calls in series (the longest run of calls that each wait "
                    "for the one before: what a clip's latency is made of, whatever the load), prompt "
                    "tokens (images and text), cost, and wall time (each clip-trial's elapsed time with "
                    "many in flight at once: it includes the queueing). "
                    f"Tokens and cost are what GPT-4o would bill for the same requests. {SIMULATED_VLM_NOTE} "
                    f"{LEGEND_MD}",
                    ("Approach",),
                    EFFICIENCY_COLUMNS,
                    blocks,
                )
            )
        elif table_id == "sweep":
            specs = [(sweep_key(s, main_scale), (f"{s:g}",)) for s in sorted(set(sweep_scales))]
            tables.append(
                PaperTable(
                    "sweep",
                    "Error-rate sweep",
                    "Ours (N_adj=2) as the simulated VLM's error rates are scaled "
                    f"(0 = no injected error, its 2D perception still errs; 1 = the default rates), on the {desk_corpus}. "
                    f"{SIMULATED_VLM_NOTE} {LEGEND_MD}",
                    ("error scale",),
                    METRIC_COLUMNS_FULL,
                    [_block(None, specs, desk, METRIC_COLUMNS_FULL, with_std)],
                )
            )
        else:
            raise ValueError(f"unknown table {table_id!r}; expected one of {', '.join(ALL_TABLES)}")
    return tables


def variants_for_tables(
    which: Sequence[str],
    datasets: Sequence[str],
    *,
    sweep_scales: Sequence[float] = DEFAULT_SWEEP_SCALES,
    main_scale: float = 1.0,
) -> dict[str, list[str]]:
    """{dataset: variant keys} the requested tables need, in the order of the tables' rows."""
    need: dict[str, list[str]] = {d: [] for d in datasets}

    def add(dataset: str, keys: Iterable[str]) -> None:
        if dataset in need:
            need[dataset] += [k for k in keys if k not in need[dataset]]

    for table_id in which:
        if table_id in ("1", "efficiency"):
            for dataset in datasets:
                add(
                    dataset,
                    [
                        k
                        for k, _ in TABLE1_ROWS
                        if not (dataset == "manitil" and k in NOT_ON_MANITIL)
                    ],
                )
        elif table_id in ("2", "3", "4", "5"):
            rows = {"2": TABLE2_ROWS, "3": TABLE3_ROWS, "4": TABLE4_ROWS, "5": TABLE5_ROWS}[
                table_id
            ]
            add("desktil", [k for k, _ in rows])
        elif table_id == "sweep":
            add("desktil", [sweep_key(s, main_scale) for s in sorted(set(sweep_scales))])
        else:
            raise ValueError(f"unknown table {table_id!r}; expected one of {', '.join(ALL_TABLES)}")
    return need


def single_run_table(name: str, figures: Figures, *, caption: str, with_std: bool) -> PaperTable:
    """The Table 1 columns for one run (the report of a run folder), efficiency appended."""
    columns = (*METRIC_COLUMNS_FULL, *EFFICIENCY_COLUMNS)
    block = _block(None, [("run", (name,))], {"run": figures}, columns, with_std)
    return PaperTable("run", "This run", caption, ("Approach",), columns, [block])
