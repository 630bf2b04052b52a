"""Reads the ground truth of a corpus. Only the evaluation calls this."""

from __future__ import annotations

import os
import sys

from egoloc_jax.evaluation.aggregate import GroundTruth
from egoloc_jax.io.corpus import iter_corpus

__all__ = ["load_truth"]


def load_truth(corpus: str | os.PathLike[str]) -> dict[str, GroundTruth]:
    """{clip name: ground truth} for every clip of `corpus` that has annotations.json.

    Clips without annotations, or that do not open, are reported on stderr and left out.
    """
    truth: dict[str, GroundTruth] = {}
    for entry in iter_corpus(corpus):
        if entry.reader is None:
            print(f"eval: skipping {entry.name}: {entry.error}", file=sys.stderr)
            continue
        annotations = entry.reader.read_annotations()
        if annotations is None:
            print(f"eval: skipping {entry.name}: no annotations.json", file=sys.stderr)
            continue
        truth[entry.name] = GroundTruth(annotations, entry.reader.num_frames)
    return truth
