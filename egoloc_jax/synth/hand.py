"""The articulated hand: forearm, wrist, palm, thumb and four fingers built from capsules and a box.

Hand coordinates: x = lateral (thumb side -x to little finger +x), y = forward (wrist to fingers),
z = back of the hand (up for a palm-down hand); the wrist joint is the origin. A grasp closes on the
point GRASP_POINT: the thumb tip and the index tip sit either side of it along x, one grip
half-width apart plus a fingertip radius, minus a little overlap so that the silhouettes meet in
the image. `aperture` 1 is the open hand of a reach, 0 the closed grip.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from egoloc_jax.synth.geometry import apply
from egoloc_jax.synth.render import Box, Capsule, Sphere

__all__ = ["GRASP_POINT", "HandGeometry", "HandPose", "grasp_point", "hand_geometry"]

GRASP_POINT = np.array([-0.030, 0.108, -0.052])
_PALM_FRONT = 0.094  # forward edge of the palm and knuckles (hand y)
# Gap between the knuckles and the object held: enough that the palm does not meet the object's
# outline in the image while the fingers are still open.
PALM_CLEARANCE = 0.035


def grasp_point(depth: float, scale: float = 1.0) -> np.ndarray:
    """The grasp point for an object `depth` deep (half-extent along the hand's forward axis).

    Deep objects are held further forward, so that they clear the palm and knuckles.
    """
    g = GRASP_POINT * scale
    g[1] = max(g[1], (_PALM_FRONT + depth + PALM_CLEARANCE) * scale)
    return g


FOREARM_RADIUS = 0.021
OPEN_GAP = 0.034  # metres each tip moves out when the hand is fully open
THUMB_OPEN = (0.0, -0.110, 0.020)  # metres the thumb tip moves when fully open
THUMB_LEAD = 1.7  # the thumb is fully open from aperture 1 / THUMB_LEAD
TIP_OVERLAP = 0.35  # of a tip radius: the tip presses slightly into the surface it touches

_KNUCKLES = {
    "index": np.array([-0.025, 0.088, 0.004]),
    "middle": np.array([-0.007, 0.092, 0.006]),
    "ring": np.array([0.011, 0.089, 0.005]),
    "little": np.array([0.027, 0.080, 0.002]),
}
_RADII = {"thumb": 0.0095, "index": 0.0085, "middle": 0.0088, "ring": 0.0082, "little": 0.0072}
# Where the curled middle, ring and little fingertips sit relative to the index tip.
_FOLLOW = {
    "middle": np.array([0.018, -0.010, 0.010]),
    "ring": np.array([0.033, -0.020, 0.018]),
    "little": np.array([0.046, -0.030, 0.026]),
}
_THUMB_BASE = np.array([-0.032, 0.026, -0.010])
_PALM_CENTRE = np.array([0.0, 0.046, 0.0])
_PALM_HALF = np.array([0.037, 0.046, 0.013])


@dataclass(frozen=True)
class HandPose:
    """Hand-to-world transform, forearm direction, aperture and the width it closes on."""

    pose: np.ndarray
    elbow: np.ndarray
    aperture: float
    grip_half_width: float
    grasp_depth: float = 0.0


@dataclass(frozen=True)
class HandGeometry:
    prims: list
    wrist: np.ndarray
    thumb_tip: np.ndarray
    index_tip: np.ndarray
    # Points and radii whose projected discs bound the palm and fingers (the hand box).
    extent_points: np.ndarray
    extent_radii: np.ndarray


def tip_targets(
    aperture: float, grip_half_width: float, scale: float, depth: float = 0.0
) -> dict[str, np.ndarray]:
    """Fingertip centres in hand coordinates for an aperture in [0, 1]."""
    g = grasp_point(depth, scale)
    r_i, r_t = _RADII["index"] * scale, _RADII["thumb"] * scale
    index = g + np.array([grip_half_width + (1 - TIP_OVERLAP) * r_i, 0.0, 0.0])
    thumb = g - np.array([grip_half_width + (1 - TIP_OVERLAP) * r_t, 0.0, 0.0])
    a = float(aperture)
    index = index + a * np.array([OPEN_GAP, 0.012, 0.014]) * scale
    # The thumb pad closes on the face nearer the camera: opened straight out it would still lie
    # across that face in the image. It swings back towards the wrist instead, and most of the
    # way at once, so that the picture shows a gap until the grip closes and soon after release.
    a_t = min(1.0, THUMB_LEAD * a)
    thumb = thumb + a_t * np.array(THUMB_OPEN) * scale
    tips = {"thumb": thumb, "index": index}
    for name, off in _FOLLOW.items():
        tips[name] = index + off * scale
    return tips


def _finger(
    base: np.ndarray, tip: np.ndarray, bend: np.ndarray, joints=(0.0, 0.42, 0.76, 1.0)
) -> list[np.ndarray]:
    """Joint centres along a quadratic Bezier from knuckle to tip: a finger arched by `bend`."""
    ctrl = 0.5 * (base + tip) + bend
    out = []
    for s in joints:
        out.append((1 - s) ** 2 * base + 2 * s * (1 - s) * ctrl + s * s * tip)
    return out


def hand_geometry(hand: HandPose, material: int, *, scale: float = 1.0) -> HandGeometry:
    """The hand's primitives in world coordinates and its landmark points."""
    tips = tip_targets(hand.aperture, hand.grip_half_width, scale, hand.grasp_depth)
    local_chains: dict[str, list[np.ndarray]] = {}
    for name, knuckle in _KNUCKLES.items():
        # Thumb and index carry the contact: three phalanges; the others two (cheaper).
        joints = (0.0, 0.42, 0.76, 1.0) if name == "index" else (0.0, 0.55, 1.0)
        local_chains[name] = _finger(
            knuckle * scale, tips[name], np.array([0.0, 0.010, 0.026]) * scale, joints
        )
    local_chains["thumb"] = _finger(
        _THUMB_BASE * scale, tips["thumb"], np.array([-0.028, -0.004, 0.006]) * scale
    )
    pose = hand.pose
    prims: list = []
    pts: list[np.ndarray] = []
    radii: list[float] = []
    wrist = pose[:3, 3].copy()
    # The forearm joins below the wrist centre: thicker than the palm, it would otherwise hide
    # the back of the hand from a camera looking down over it.
    joint = apply(pose, np.array([0.0, -0.004, -0.008]) * scale)
    prims.append(Capsule(material, joint, hand.elbow, FOREARM_RADIUS * scale))
    prims.append(Sphere(material, joint, 0.019 * scale))
    palm_pose = pose.copy()
    palm_pose[:3, 3] = apply(pose, _PALM_CENTRE * scale)
    prims.append(Box(material, palm_pose, _PALM_HALF * scale))
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    pts.extend(apply(palm_pose, corners * _PALM_HALF * scale))
    radii.extend([0.0] * 8)
    for name, chain in local_chains.items():
        world = apply(pose, np.array(chain))
        r = _RADII[name] * scale
        for a, b in itertools.pairwise(world):
            prims.append(Capsule(material, a, b, r))
        pts.extend(world)
        radii.extend([r] * len(world))
    return HandGeometry(
        prims=prims,
        wrist=wrist,
        thumb_tip=apply(pose, tips["thumb"]),
        index_tip=apply(pose, tips["index"]),
        extent_points=np.array(pts),
        extent_radii=np.array(radii),
    )
