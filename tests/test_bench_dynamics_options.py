"""benchmarks/bench_dynamics.py's registration-level option."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import bench_dynamics


def test_levels_parse_into_the_registration_config() -> None:
    levels = bench_dynamics.parse_levels("16,3,0.1; 8,2,0.03")
    assert levels == ((16, 3, 0.1), (8, 2, 0.03))
    options = bench_dynamics.motion_options(levels)
    assert options.egomotion.icp.levels == levels
    # Everything else stays the stage's default.
    default = bench_dynamics.motion_options(None)
    assert options.egomotion.icp.loss == default.egomotion.icp.loss
    assert options.egomotion.keyframe_every == default.egomotion.keyframe_every


@pytest.mark.parametrize("spec", ["", "8,3", "a,b,c", "8,3,0.1;4"])
def test_bad_levels_are_refused(spec: str) -> None:
    with pytest.raises(SystemExit, match="icp-levels"):
        bench_dynamics.parse_levels(spec)
