"""EgoLoc's logic with a perfect judge: what the method loses when no VLM answer is wrong.

The simulated VLM judges pixels, so even at zero injected error (`egoloc run --sim-error-scale 0`)
it makes the 2D mistakes a picture invites. This benchmark runs the same per-clip state machine
(anchor sampling with exclusion from the motion records, discriminator, resampling on "neither",
localizer, checker, feedback round, merging, pairing) with `PerfectJudge`, which answers from the
true in-contact flags, then scores the result like `egoloc eval` and says why each miss happened.
Every miss it reports is the method's, not the judge's.

    python -m benchmarks.perfect_judge CORPUS [--motion-dir DIR] [--out DIR] [--trials 1]
        [--n-adj 2] [--n-ac 5] [--window-stride-s 0] [--unpaired drop|keep]

Motion records come from --motion-dir when it has them (`egoloc dynamics --out DIR`, or a run's
OUT/dynamics), else the motion stage runs here. It writes OUT/results.jsonl (the run's format, usage
zero: no VLM is called) and OUT/eval.json.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import json
import re
import sys
import time
from pathlib import Path

from egoloc_jax.baselines.strategies import localize_clip
from egoloc_jax.evaluation.aggregate import score_results
from egoloc_jax.evaluation.corpus_truth import load_truth
from egoloc_jax.evaluation.perfect_judge import PerfectJudge, in_contact_flags
from egoloc_jax.evaluation.tables import format_table
from egoloc_jax.io.corpus import iter_corpus
from egoloc_jax.motion.record import ClipMotion, load_motion
from egoloc_jax.motion.stage import MotionOptions, run_motion
from egoloc_jax.pipeline.config import MethodConfig
from egoloc_jax.pipeline.runner import anchor_drawer
from egoloc_jax.report.failures import explain_record


def motion_records(corpus: Path, motion_dir: Path | None, options: MotionOptions):
    """{clip: ClipMotion}, loaded where --motion-dir has the record, computed otherwise."""
    records: dict[str, ClipMotion] = {}
    todo = []
    for entry in iter_corpus(corpus):
        path = motion_dir / f"{entry.name}.npz" if motion_dir else None
        if path is not None and path.is_file():
            records[entry.name] = load_motion(path)
            if entry.reader is not None:
                entry.reader.close()
        else:
            todo.append(entry)
    if todo:
        print(f"motion stage on {len(todo)} clips without a record", file=sys.stderr)
        for record in run_motion(iter(todo), options):
            records[record.name] = record
    return records


async def localize_all(records, truth, config: MethodConfig, trials: int, seed: int):
    lines = []
    for name, motion in sorted(records.items()):
        if name not in truth or motion.status != "ok":
            continue
        gt = truth[name]
        judge = PerfectJudge(in_contact_flags(gt.annotations, gt.num_frames))
        pools = motion.anchor_pools()
        for trial in range(trials):
            found = await localize_clip(
                config,
                pools=pools,
                roles=judge,
                draw=anchor_drawer(seed, trial, name, config.n_ac),
                hands=None,
                num_frames=motion.num_frames,
                fps=motion.fps,
                clip=name,
                seed=seed,
                trial=trial,
            )
            lines.append(
                {
                    "clip": name,
                    "trial": trial,
                    "status": "ok",
                    "contact": list(found.timeline.contact),
                    "separation": list(found.timeline.separation),
                    "segments": [list(s) for s in found.timeline.segments],
                    "calls": [c.to_json() for c in found.calls],
                    "raw_contact": list(found.raw_contact),
                    "raw_separation": list(found.raw_separation),
                    "n_pools": len(pools),
                }
            )
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("corpus", type=Path)
    parser.add_argument("--motion-dir", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=Path("out/perfect_judge"))
    parser.add_argument("--trials", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-adj", type=int, default=2)
    parser.add_argument("--n-ac", type=int, default=5)
    parser.add_argument("--window-stride-s", type=float, default=0.0)
    parser.add_argument("--unpaired", choices=["drop", "keep"], default="drop")
    args = parser.parse_args()

    config = MethodConfig(
        n_adj=args.n_adj,
        n_ac=args.n_ac,
        window_stride_s=args.window_stride_s,
        unpaired=args.unpaired,
    )
    truth = load_truth(args.corpus)
    if not truth:
        print(f"perfect_judge: {args.corpus}: no clip with annotations.json", file=sys.stderr)
        return 2
    start = time.perf_counter()
    records = motion_records(
        args.corpus, args.motion_dir, MotionOptions(n_adj=config.n_adj, n_ac=config.n_ac)
    )
    lines = asyncio.run(localize_all(records, truth, config, args.trials, args.seed))
    wall = time.perf_counter() - start

    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "results.jsonl").open("w") as handle:
        for line in lines:
            handle.write(json.dumps(line) + "\n")
    score = score_results(lines, truth)
    (args.out / "eval.json").write_text(
        json.dumps(
            {"judge": "perfect (true in-contact flags)", "overall": score.overall}
            | {"overall_std": score.overall_std, "per_clip": score.per_clip},
            indent=1,
        )
    )
    print(
        format_table(
            f"{score.clips} clips, {score.trials} trial(s), perfect judge (true in-contact "
            f"flags, no VLM), {wall:.1f} s",
            [(f"EgoLoc (N_adj={config.n_adj}), perfect judge", score.overall, score.overall_std)],
        )
    )
    causes: collections.Counter[str] = collections.Counter()
    for line in lines:
        gt = truth[line["clip"]]
        why = explain_record(line, list(gt.annotations.contact), list(gt.annotations.separation))
        for part in why.split("; "):
            if part.startswith(("missed", "extra")) or " off by " in part:
                kind = re.sub(r"-?\+?\d+", "N", part)
                causes[kind] += 1
    if causes:
        print("why transitions went wrong (counts over clip-trials):")
        for cause, count in causes.most_common():
            print(f"  {count:4d}  {cause}")
    print(f"results: {args.out / 'results.jsonl'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
