"""Tables in the layout of the paper's Table 1: SR at three tolerances, MAE, MoF, IoU."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

__all__ = ["SIMULATED_VLM_NOTE", "format_table"]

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
