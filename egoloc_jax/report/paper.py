"""`egoloc paper`: every method variant the paper's tables need, run, scored and laid out.

Layout of the output folder DIR:

- corpora/desktil, corpora/manitil: the synthetic corpora, when none is given (DeskTIL-like:
  the same number of clips at each clutter level, low then mid then high; ManiTIL-like: N clips);
- runs/<dataset>/<variant>/: one ordinary run folder per variant (`egoloc run`'s layout), through
  the same runner, orchestrator and cache; a rerun skips finished clip-trials. Variants with the same
  motion options reuse the first one's motion records (RunOptions.motion_dir), so the motion stage
  runs once per corpus and motion setting;
- tables.md, tables.json: the tables, and every figure (mean and std over trials, per method and
  dataset, with efficiency and the per-clip figures the report reads);
- report.html: the visual report (egoloc_jax.report.html).

All figures come from the simulated VLM: they measure the pipeline, not GPT-4o.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from egoloc_jax.evaluation.tables import (
    ALL_TABLES,
    DEFAULT_SWEEP_SCALES,
    MAIN_VARIANT,
    PAPER_DATASETS,
    SIMULATED_VLM_NOTE,
    Figures,
    build_tables,
    variants_for_tables,
)
from egoloc_jax.report.variants import Variant, resolve_variant

__all__ = ["PAPER_FORMAT", "PaperInterrupted", "PaperOptions", "run_paper"]

PAPER_FORMAT = "egoloc-paper/1"
CLUTTER_LEVELS = ("low", "mid", "high")


@dataclass(frozen=True)
class PaperOptions:
    out: Path
    desktil: Path | None = None
    manitil: Path | None = None
    desktil_per_level: int = 50
    manitil_clips: int = 80
    trials: int = 5
    tables: tuple[str, ...] = ALL_TABLES
    sim_error_scale: float = 1.0
    sweep_scales: tuple[float, ...] = DEFAULT_SWEEP_SCALES
    seed: int = 0
    synth_seed: int = 1
    size: tuple[int, int] = (424, 240)
    workers: int | None = None
    save_prompts: bool = False
    concurrency: int = 64
    report: bool = True
    report_max_clips: int = 12
    stream: TextIO = field(default=sys.stdout, repr=False)


class PaperInterrupted(Exception):
    """A variant's run was stopped by a signal: its partial results are not scored and no later
    variant starts. Rerunning the same command resumes that variant where it stopped."""

    def __init__(self, signal_name: str, variant: str) -> None:
        super().__init__(
            f"{variant}: stopped by {signal_name}; rerun the same command to resume "
            "(finished clip-trials and received answers are kept)"
        )
        self.signal_name = signal_name
        self.variant = variant


def _say(options: PaperOptions, text: str) -> None:
    print(text, file=options.stream, flush=True)


def _datasets_needed(tables: Sequence[str]) -> list[str]:
    needed = ["desktil"] if tables else []
    if any(t in ("1", "efficiency") for t in tables):
        needed.append("manitil")
    return needed


def _missing_indices(folder: Path, preset: str, indices: range) -> list[int]:
    return [i for i in indices if not (folder / f"{preset}_{i:05d}" / "annotations.json").is_file()]


def _synthesize(options: PaperOptions, dataset: str) -> Path:
    from egoloc_jax.synth import write_corpus

    folder = options.out / "corpora" / dataset
    if dataset == "desktil":
        n = options.desktil_per_level
        parts = [(level, range(k * n, (k + 1) * n)) for k, level in enumerate(CLUTTER_LEVELS)]
    else:
        parts = [(None, range(options.manitil_clips))]
    for clutter, indices in parts:
        missing = _missing_indices(folder, dataset, indices)
        # Each clip depends only on (seed, preset, index, options): contiguous runs of missing
        # indices are written with write_corpus's start, and a resumed synthesis writes the rest.
        runs: list[list[int]] = []
        for i in missing:
            if runs and runs[-1][-1] == i - 1:
                runs[-1].append(i)
            else:
                runs.append([i])
        for chunk in runs:
            _say(options, f"synth {dataset} ({clutter or 'mixed'} clutter): {len(chunk)} clips")
            write_corpus(
                folder,
                preset=dataset,
                clips=len(chunk),
                start=chunk[0],
                seed=options.synth_seed,
                clutter=clutter or "mixed",
                size=options.size,
                workers=options.workers,
                progress=False,
            )
    return folder


def _describe_corpus(dataset: str, corpus: Path) -> dict[str, Any]:
    from egoloc_jax.io.corpus import clip_dirs

    dirs = clip_dirs(corpus)
    clutter: Counter[str] = Counter()
    fps: set[float] = set()
    for d in dirs:
        info = d / "gt" / "info.json"
        if info.is_file():
            meta = json.loads(info.read_text())
            clutter[str(meta.get("clutter", "?"))] += 1
            fps.add(float(meta.get("fps", 0)))
    title = dict(PAPER_DATASETS)[dataset]
    levels = ", ".join(f"{clutter[k]} {k}" for k in (*CLUTTER_LEVELS, "mixed") if clutter.get(k))
    text = f"synthetic {title} corpus ({len(dirs)} clips"
    if dataset == "desktil" and levels:
        text += f": {levels} clutter"
    if fps:
        text += f", {'/'.join(f'{f:g}' for f in sorted(fps))} fps"
    text += ")"
    return {
        "clips": len(dirs),
        "clutter": dict(clutter),
        "description": text,
        "names": [d.name for d in dirs],
    }


def _finished(run_dir: Path, names: Sequence[str], trials: int) -> bool:
    from egoloc_jax.pipeline.results import read_results

    done = {
        (r["clip"], int(r["trial"]))
        for r in read_results(run_dir / "results.jsonl")
        if r.get("status") == "ok"
    }
    return all((n, t) in done for n in names for t in range(trials))


def _run_variant(
    options: PaperOptions,
    corpus: Path,
    run_dir: Path,
    variant: Variant,
    motion_dir: Path | None,
) -> dict[str, Any]:
    from egoloc_jax.pipeline.runner import RunOptions, VLMEndpoint, run_corpus

    run_fields = {f.name for f in dataclasses.fields(RunOptions)}
    extra: dict[str, Any] = {}
    if motion_dir is not None and "motion_dir" in run_fields and motion_dir.is_dir():
        extra["motion_dir"] = motion_dir
    run_options = RunOptions(
        trials=options.trials,
        seed=options.seed,
        method=variant.method,
        # Only the main variant's prompts: they are what the report shows, and a ManiTIL-like clip
        # sends over a hundred images per trial.
        save_prompts=options.save_prompts and variant.key == MAIN_VARIANT,
        concurrency=options.concurrency,
        # A line a minute on standard error: a ManiTIL-like variant runs for many minutes.
        progress=True,
        **extra,
    )
    vlm = VLMEndpoint(kind="sim", sim_error_scale=variant.error_scale, sim_seed=options.seed)
    summary = run_corpus(corpus, run_dir, vlm=vlm, options=run_options)
    return summary.to_json()


def _score(run_dir: Path, truth: dict) -> dict[str, Any]:
    from egoloc_jax.evaluation.aggregate import score_results
    from egoloc_jax.evaluation.efficiency import run_efficiency
    from egoloc_jax.pipeline.results import read_results

    records = read_results(run_dir / "results.jsonl")
    score = score_results(records, truth)
    events = {
        name: len(gt.annotations.contact) + len(gt.annotations.separation)
        for name, gt in truth.items()
    }
    efficiency = run_efficiency([r for r in records if r["clip"] in truth], events)
    return score.to_json() | {"efficiency": efficiency.to_json()}


def _relative(path: Path, root: Path) -> str:
    try:
        return str(path.resolve().relative_to(root.resolve()))
    except ValueError:
        return str(path.resolve())


def run_paper(options: PaperOptions) -> dict[str, Any]:
    """Synthesize (if needed), run, score and lay out; returns the tables.json payload."""
    from egoloc_jax.evaluation.corpus_truth import load_truth

    for table_id in options.tables:
        if table_id not in ALL_TABLES:
            raise ValueError(
                f"--tables: unknown table {table_id!r} (known: {', '.join(ALL_TABLES)})"
            )
    out = options.out
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    datasets = _datasets_needed(options.tables)
    need = variants_for_tables(
        options.tables,
        datasets,
        sweep_scales=options.sweep_scales,
        main_scale=options.sim_error_scale,
    )
    payload: dict[str, Any] = {
        "format": PAPER_FORMAT,
        "note": SIMULATED_VLM_NOTE,
        "simulated_vlm": True,
        "trials": options.trials,
        "seed": options.seed,
        "sim_error_scale": options.sim_error_scale,
        "sweep_scales": list(options.sweep_scales),
        "requested_tables": list(options.tables),
        "datasets": {},
        "variants": {},
    }
    figures: dict[str, dict[str, Figures | str]] = {}
    for dataset in datasets:
        given = options.desktil if dataset == "desktil" else options.manitil
        corpus = given if given is not None else _synthesize(options, dataset)
        described = _describe_corpus(dataset, corpus)
        names = described.pop("names")
        payload["datasets"][dataset] = described | {"corpus": _relative(corpus, out)}
        truth = load_truth(corpus)
        keys = need[dataset]
        figures[dataset] = {}
        payload["variants"][dataset] = {}
        motion_sources: dict[str, Path] = {}
        for index, key in enumerate(keys, 1):
            variant = resolve_variant(key, options.sim_error_scale)
            run_dir = out / "runs" / dataset / variant.folder
            entry: dict[str, Any] = {
                "folder": _relative(run_dir, out),
                "fields": variant.fields,
                "error_scale": variant.error_scale,
            }
            prefix = f"[{dataset} {index}/{len(keys)}] {key}"
            if variant.method is None:
                _say(options, f"{prefix}: {variant.unavailable}")
                entry |= {"status": "not available", "reason": variant.unavailable}
                figures[dataset][key] = "not available"
                payload["variants"][dataset][key] = entry
                continue
            entry["method"] = dataclasses.asdict(variant.method)
            t0 = time.perf_counter()
            source = motion_sources.get(variant.motion_key)
            if source is not None:
                entry["motion_from"] = _relative(source, out)
            try:
                if _finished(run_dir, names, options.trials):
                    _say(options, f"{prefix}: finished before, scoring")
                else:
                    reuse = f", motion from {source.parent.name}" if source else ""
                    _say(
                        options,
                        f"{prefix}: running {len(names)} clips x {options.trials} trials"
                        f" (error scale {variant.error_scale:g}{reuse})",
                    )
                    entry["run"] = _run_variant(options, corpus, run_dir, variant, source)
                    if entry["run"].get("interrupted"):
                        raise PaperInterrupted(entry["run"]["interrupted"], prefix)
                scored = _score(run_dir, truth)
            except PaperInterrupted:
                raise
            except Exception as exc:  # one variant failing never loses the others
                reason = f"failed: {type(exc).__name__}: {exc}"
                _say(options, f"{prefix}: {reason}")
                entry |= {"status": "failed", "reason": reason}
                figures[dataset][key] = reason
                payload["variants"][dataset][key] = entry
                continue
            motion_sources.setdefault(variant.motion_key, run_dir / "dynamics")
            entry |= {"status": "ok", "wall_s": time.perf_counter() - t0} | scored
            eff = scored["efficiency"]["overall"]
            figures[dataset][key] = Figures(
                means=scored["overall"],
                stds=scored["overall_std"],
                efficiency=eff,
                clips=scored["clips"],
                trials=scored["trials"],
            )
            sr5, mae = scored["overall"].get("SR@5"), scored["overall"].get("MAE")
            _say(
                options,
                f"{prefix}: done in {entry['wall_s']:.1f} s; SR@5 {_num(sr5)}, MAE {_num(mae)}, "
                f"{_num(eff.get('calls'), 1)} VLM calls/clip, {scored['failed']} failed",
            )
            payload["variants"][dataset][key] = entry
    corpora = {d: payload["datasets"][d]["description"] for d in datasets}
    tables = build_tables(
        figures,
        corpora=corpora,
        which=options.tables,
        sweep_scales=options.sweep_scales,
        main_scale=options.sim_error_scale,
        with_std=options.trials > 1,
    )
    payload["tables"] = [t.to_json() for t in tables]
    payload["wall_s"] = time.perf_counter() - started
    (out / "tables.json").write_text(json.dumps(payload, indent=1, ensure_ascii=False))
    (out / "tables.md").write_text(_markdown(payload, tables), encoding="utf-8")
    for table in tables:
        _say(options, "\n" + table.to_text())
    _say(options, f"\ntables: {out / 'tables.md'}, figures: {out / 'tables.json'}")
    if options.report:
        from egoloc_jax.report.html import write_report

        target = write_report(out, html=out / "report.html", max_clips=options.report_max_clips)
        _say(options, f"report: {target}")
    return payload


def _num(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _markdown(payload: dict[str, Any], tables: Sequence[Any]) -> str:
    lines = [
        "# EgoLoc-JAX: the paper's tables on synthetic corpora",
        "",
        f"> {SIMULATED_VLM_NOTE}",
        "",
        f"{payload['trials']} trial(s) per clip, seed {payload['seed']}, simulated-VLM error scale "
        f"{payload['sim_error_scale']:g}. Corpora: "
        + "; ".join(f"{d}: {v['description']}" for d, v in payload["datasets"].items())
        + ".",
        "",
    ]
    for table in tables:
        lines += [table.to_markdown(), ""]
    missing = [
        f"- {dataset} / {key}: {entry['reason']}"
        for dataset, entries in payload["variants"].items()
        for key, entry in entries.items()
        if entry["status"] != "ok"
    ]
    if missing:
        lines += ["Variants without figures (listed, not faked):", "", *missing, ""]
    return "\n".join(lines)
