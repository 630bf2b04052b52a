"""The motion flags shared by `egoloc dynamics` and `egoloc run` reach MotionOptions."""

import argparse

import pytest
from egoloc_jax.kernels.egomotion import EgomotionConfig

from egoloc_jax.cli._motion_args import (
    _DEFAULT_LEVELS,
    add_motion_arguments,
    motion_fields,
    parse_icp_levels,
)
from egoloc_jax.motion.stage import MotionOptions


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_motion_arguments(parser)
    return parser.parse_args(list(argv))


def test_defaults_leave_motion_options_as_they_are() -> None:
    assert MotionOptions(**motion_fields(parse())) == MotionOptions()


def test_flags_set_the_near_hand_radius_max_minima_and_2d_egomotion() -> None:
    options = MotionOptions(
        **motion_fields(
            parse("--near-hand-radius", "0", "--max-minima", "12", "--egomotion-2d", "none")
        )
    )
    assert options.egomotion.icp.near_hand_radius_m == 0.0
    assert options.egomotion.icp.loss == EgomotionConfig().icp.loss  # the rest stays the default
    assert options.max_minima == 12 and options.egomotion_2d == "none"


def test_gap_pools_flag_sets_the_stretch_and_zero_turns_it_off() -> None:
    assert MotionOptions(**motion_fields(parse("--gap-pools-s", "2.5"))).gap_min_s == 2.5
    assert MotionOptions(**motion_fields(parse("--gap-pools-s", "0"))).gap_min_s is None


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (("--near-hand-radius", "-0.1"), "--near-hand-radius"),
        (("--max-minima", "0"), "--max-minima"),
        (("--gap-pools-s", "-1"), "--gap-pools-s"),
        (("--icp-levels", "8,3"), "--icp-levels"),
        (("--icp-levels", "8,0,0.1"), "--icp-levels"),
        (("--icp-levels", "8,3,0"), "--icp-levels"),
        (("--icp-levels", ";"), "--icp-levels"),
    ],
)
def test_bad_values_name_the_flag(argv, field) -> None:
    with pytest.raises(ValueError, match=field):
        motion_fields(parse(*argv))


def test_icp_levels_flag_sets_the_levels_and_keeps_the_rest() -> None:
    options = MotionOptions(
        **motion_fields(parse("--icp-levels", "16,3,0.1; 8,2,0.03", "--near-hand-radius", "0.3"))
    )
    assert options.egomotion.icp.levels == ((16, 3, 0.1), (8, 2, 0.03))
    assert options.egomotion.icp.near_hand_radius_m == 0.3
    assert options.egomotion.icp.prior_trans == EgomotionConfig().icp.prior_trans


def test_the_help_states_the_registrations_real_default() -> None:
    assert parse_icp_levels(_DEFAULT_LEVELS) == EgomotionConfig().icp.levels
