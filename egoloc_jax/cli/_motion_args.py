"""The motion-stage options that `egoloc dynamics` and `egoloc run` share, parsed in one place."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

# EgomotionConfig's levels, spelled out so that building the parser imports no JAX; a test
# keeps the two equal.
_DEFAULT_LEVELS = "8,3,0.1;4,3,0.03"


def parse_icp_levels(spec: str) -> tuple[tuple[int, int, float], ...]:
    """'stride,iterations,metres;...' as IcpConfig.levels; ValueError naming --icp-levels."""
    try:
        levels = tuple(
            (int(a), int(b), float(c))
            for a, b, c in (part.split(",") for part in spec.split(";") if part.strip())
        )
    except ValueError as exc:
        raise ValueError(
            f"--icp-levels {spec!r}: expected 'stride,iterations,metres;...', coarse to fine"
        ) from exc
    if not levels:
        raise ValueError(f"--icp-levels {spec!r}: no level")
    return levels  # the ranges are IcpConfig's to check (motion_fields names the flag)


def add_motion_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--egomotion-2d",
        choices=("auto", "none", "homography"),
        default="auto",
        help="camera motion in the 2D mode: a background homography chained to frame 0, none, or "
        "auto (homography on clips without depth; default)",
    )
    parser.add_argument(
        "--near-hand-radius",
        type=float,
        default=None,
        metavar="M",
        help="metres around the wrist that the camera registration first leaves out, then admits "
        "back only where the scene's pose explains them, so a door or drawer the hand moves does "
        "not drag the camera (default 0.45; 0 registers every point but the hand's)",
    )
    parser.add_argument(
        "--icp-levels",
        default=None,
        metavar="SPEC",
        help="camera registration levels, coarse to fine, as 'stride,iterations,metres;...' "
        "(grid stride in pixels, Gauss-Newton steps, pair rejection distance; default "
        f"'{_DEFAULT_LEVELS}'). '16,3,0.1;8,3,0.03' is about twice as fast for more drift "
        "(README, Performance)",
    )
    parser.add_argument(
        "--max-minima",
        type=int,
        default=None,
        metavar="N",
        help="speed minima kept per clip (default: sized per clip length so that none is lost)",
    )
    parser.add_argument(
        "--gap-pools-s",
        type=float,
        default=1.0,
        metavar="S",
        help="a stretch of at least S seconds where the wrist was not seen (the hand out of view) "
        "gets uniform anchor pools of its own; 0 turns that off (default 1)",
    )


def motion_fields(args: argparse.Namespace) -> dict[str, Any]:
    """MotionOptions keyword arguments from the shared flags (defaults left to MotionOptions)."""
    from egoloc_jax.kernels.egomotion import EgomotionConfig

    if args.near_hand_radius is not None and args.near_hand_radius < 0:
        raise ValueError(f"--near-hand-radius: must be >= 0, got {args.near_hand_radius}")
    if args.max_minima is not None and args.max_minima < 1:
        raise ValueError(f"--max-minima: must be >= 1, got {args.max_minima}")
    if not args.gap_pools_s >= 0:
        raise ValueError(f"--gap-pools-s: must be >= 0, got {args.gap_pools_s}")
    fields: dict[str, Any] = {
        "egomotion_2d": args.egomotion_2d,
        "max_minima": args.max_minima,
        "gap_min_s": args.gap_pools_s or None,
    }
    icp_changes: dict[str, Any] = {}
    if args.near_hand_radius is not None:
        icp_changes["near_hand_radius_m"] = args.near_hand_radius
    if args.icp_levels is not None:
        icp_changes["levels"] = parse_icp_levels(args.icp_levels)
    if icp_changes:
        default = EgomotionConfig()
        try:
            icp = dataclasses.replace(default.icp, **icp_changes)
        except ValueError as exc:  # the radius was checked above: only the levels are left
            raise ValueError(f"--icp-levels: {exc}") from exc
        fields["egomotion"] = dataclasses.replace(default, icp=icp)
    return fields
