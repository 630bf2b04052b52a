"""The synthetic egocentric RGB-D world with exact ground truth (issue 2, section 3).

`generate_clip` renders one clip of a preset (desktil: one interaction, about 6 s at 5 fps;
manitil: 2 to 6 interactions of one task kind, 30 fps, 10 to 40 s) into a `Clip` and its
`GroundTruth`; `write_synthetic_clip` writes both; `write_corpus` writes many in parallel. The
pipeline must never read `annotations.json` or `gt/`: they exist for evaluation and checks.
"""

from egoloc_jax.synth.clip import (
    GT_FORMAT,
    GroundTruth,
    clip_rng,
    generate_clip,
    read_ground_truth,
    resolve_clutter,
    write_synthetic_clip,
)
from egoloc_jax.synth.corpus import write_corpus
from egoloc_jax.synth.plan import CLUTTER_LEVELS, PRESETS, RARE_CASE_PROBABILITY, TASK_KINDS
from egoloc_jax.synth.sensor import d435i_intrinsics
from egoloc_jax.synth.sheets import write_contact_sheets

__all__ = [
    "CLUTTER_LEVELS",
    "GT_FORMAT",
    "PRESETS",
    "RARE_CASE_PROBABILITY",
    "TASK_KINDS",
    "GroundTruth",
    "clip_rng",
    "d435i_intrinsics",
    "generate_clip",
    "read_ground_truth",
    "resolve_clutter",
    "write_contact_sheets",
    "write_corpus",
    "write_synthetic_clip",
]
