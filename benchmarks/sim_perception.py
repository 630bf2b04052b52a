"""How well the simulated VLM's eyes read the pictures EgoLoc sends, against the true contact.

The simulated VLM judges pixels (egoloc_jax.simvlm.perception), so its 2D mistakes bound what the
method can reach even with no injected error. This measures them directly, with no run: for
anchors every `--stride` frames of each clip it builds the discriminator's crop pair and the
checker's frame exactly as the pipeline does (same hand boxes, JPEG policy), judges them, and
compares with the true in-contact flags of annotations.json (an evaluation-only read):

- per picture: the share of discriminator crops and checker frames whose perceived state is the
  true one, and the two error rates (apart read as contact, contact read as apart);
- per window: the discriminator's verdict (contact, separation, neither) against the true
  transition between the window's first and last frames, as a confusion table.

    python -m benchmarks.sim_perception CORPUS [--clips 40] [--stride 2] [--n-adj 2]
        [--param NAME=VALUE ...] [--plain-change]

--param overrides a PerceptionParams field (for example bridge_min_scale=0.5, the value before
this was measured); --plain-change scores the discriminator by the in-contact states alone, the
rule before it told objects apart. Figures describe the simulated VLM, not GPT-4o.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import itertools
import json
import sys
from pathlib import Path

from egoloc_jax.evaluation.perfect_judge import in_contact_flags
from egoloc_jax.io.corpus import iter_corpus
from egoloc_jax.simvlm.images import split_pair
from egoloc_jax.simvlm.judge import flag_change, state_change
from egoloc_jax.simvlm.perception import ContactState, PerceptionParams, judge_contact
from egoloc_jax.visual.encode import decode_jpeg
from egoloc_jax.visual.prompt_images import checker_images, discriminator_images
from egoloc_jax.visual.window import window_frames

KINDS = ("contact", "separation", "neither")


def _bgr(prompt) -> object:
    # The server decodes the JPEG it receives; OpenCV's perception works in BGR.
    return decode_jpeg(prompt.images[0].data)[..., ::-1].copy()


def _plain_change(before: ContactState, after: ContactState) -> str:
    return flag_change(before.in_contact, after.in_contact)


def _parse_params(items: list[str]) -> PerceptionParams:
    fields = {f.name for f in dataclasses.fields(PerceptionParams)}
    overrides = {}
    for item in items:
        name, _, value = item.partition("=")
        if name not in fields or not value:
            raise SystemExit(
                f"--param {item!r}: expected NAME=VALUE with NAME a PerceptionParams field"
            )
        overrides[name] = type(getattr(PerceptionParams(), name))(json.loads(value))
    return dataclasses.replace(PerceptionParams(), **overrides)


def measure(
    corpus: Path,
    *,
    clips: int,
    stride: int,
    n_adj: int,
    params: PerceptionParams,
    plain_change: bool,
) -> dict:
    pictures = {
        role: {"right": 0, "total": 0, "apart_read_contact": 0, "apart": 0,
               "contact_read_apart": 0, "contact": 0}
        for role in ("discriminator_crop", "checker_frame")
    }  # fmt: skip
    confusion: collections.Counter = collections.Counter()
    verdict = _plain_change if plain_change else state_change
    used = 0
    for entry in itertools.islice(iter_corpus(corpus), clips):
        reader = entry.reader
        if reader is None:
            continue
        annotations = reader.read_annotations()
        if annotations is None:
            reader.close()
            continue
        n = reader.num_frames
        flags = in_contact_flags(annotations, n)
        rgb = [reader.read_rgb(t) for t in range(n)]
        hands = reader.hands()
        for anchor in range(0, n, stride):
            window = window_frames(anchor, n_adj, n)
            left, right = split_pair(_bgr(discriminator_images(rgb, window, hands)))
            states = (judge_contact(left, params), judge_contact(right, params))
            seen = [
                ("discriminator_crop", states[0], flags[window.first]),
                ("discriminator_crop", states[1], flags[window.last]),
                (
                    "checker_frame",
                    judge_contact(_bgr(checker_images(rgb, window.first)), params),
                    flags[window.first],
                ),
            ]
            for role, state, truth in seen:
                row = pictures[role]
                row["total"] += 1
                row["right"] += state.in_contact == bool(truth)
                if truth:
                    row["contact"] += 1
                    row["contact_read_apart"] += not state.in_contact
                else:
                    row["apart"] += 1
                    row["apart_read_contact"] += state.in_contact
            truth_kind = flag_change(bool(flags[window.first]), bool(flags[window.last]))
            confusion[(truth_kind, verdict(*states))] += 1
        reader.close()
        used += 1
    return {"clips": used, "pictures": pictures, "confusion": confusion}


def report(figures: dict) -> str:
    lines = [f"clips: {figures['clips']} (simulated VLM perception, not GPT-4o)", ""]
    lines.append("picture             accuracy  apart read as contact  contact read as apart")
    for role, row in figures["pictures"].items():
        acc = row["right"] / max(row["total"], 1)
        fp = row["apart_read_contact"] / max(row["apart"], 1)
        fn = row["contact_read_apart"] / max(row["contact"], 1)
        lines.append(
            f"{role:<19} {acc:8.3f}  {fp:5.3f} of {row['apart']:<14} {fn:5.3f} of {row['contact']}"
        )
    lines += ["", "discriminator: true transition -> verdict"]
    lines.append("true \\ verdict   " + "  ".join(f"{k:>10}" for k in KINDS) + "       total")
    for truth in KINDS:
        counts = [figures["confusion"][(truth, v)] for v in KINDS]
        lines.append(
            f"{truth:<16} " + "  ".join(f"{c:>10}" for c in counts) + f"  {sum(counts):>10}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("corpus", type=Path)
    parser.add_argument("--clips", type=int, default=40, help="clips to read (default 40)")
    parser.add_argument("--stride", type=int, default=2, help="frames between anchors (default 2)")
    parser.add_argument("--n-adj", type=int, default=2, help="grid side N_adj (default 2)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--plain-change", action="store_true")
    args = parser.parse_args(argv)
    if not args.corpus.is_dir():
        parser.error(f"corpus {args.corpus}: no such folder")
    if args.clips < 1 or args.stride < 1 or args.n_adj < 1:
        parser.error("--clips, --stride and --n-adj must be at least 1")
    figures = measure(
        args.corpus,
        clips=args.clips,
        stride=args.stride,
        n_adj=args.n_adj,
        params=_parse_params(args.param),
        plain_change=args.plain_change,
    )
    print(report(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
