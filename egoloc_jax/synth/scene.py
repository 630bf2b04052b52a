"""The room, its furniture and the objects on the desk.

World coordinates: metres, z up, the desk top at z = 0, x to the right of the seated person and
y away from them. Objects carry a pose that maps their local frame (origin at the centre of the
base, z up) to the world; drawers and doors carry the pose of their moving part.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from egoloc_jax.synth import palette
from egoloc_jax.synth.geometry import rigid, rot_z, translation
from egoloc_jax.synth.render import Box, Capsule, Cylinder, Room

__all__ = [
    "DESK_REGION",
    "MATERIAL_SKIN",
    "Material",
    "ObjectSpec",
    "door_cabinet",
    "drawer_cabinet",
    "object_primitives",
    "static_primitives",
]

# Where free objects may stand: x range, y range on the desk top.
DESK_REGION = ((-0.27, 0.30), (-0.02, 0.32))

MATERIAL_FLOOR, MATERIAL_WALL, MATERIAL_CEILING, MATERIAL_DESK = 0, 1, 2, 3
MATERIAL_SHELF, MATERIAL_DARK, MATERIAL_CABINET, MATERIAL_SKIN = 4, 5, 6, 7
FIRST_OBJECT_MATERIAL = 8


@dataclass(frozen=True)
class Material:
    albedo: tuple[int, int, int]
    mask: int  # value in masks.npz: 0 static scene, 1 hand, 2 + k object k
    dark: bool = False  # absorbs the depth sensor's infrared pattern


BASE_MATERIALS: tuple[Material, ...] = (
    Material(palette.FLOOR, 0),
    Material(palette.WALL, 0),
    Material(palette.CEILING, 0),
    Material(palette.DESK, 0),
    Material(palette.SHELF, 0),
    Material(palette.DARK, 0, dark=True),
    Material(palette.CABINET, 0),
    Material(palette.SKIN, 1),
)


@dataclass
class ObjectSpec:
    """One object. `size` holds kind-specific dimensions (metres); `material` its colour slot."""

    id: int
    kind: str  # box | cylinder | bottle | drawer | door
    colour: int  # index into palette.OBJECT_COLOURS
    size: dict[str, float]
    pose: np.ndarray  # rest pose (world)
    role: str = "distractor"
    similar_to_target: bool = False
    behind_path: bool = False
    material: int = 0
    extra: dict[str, object] = field(default_factory=dict)

    @property
    def footprint(self) -> float:
        s = self.size
        if self.kind == "box":
            return float(np.hypot(s["w"], s["d"]) / 2)
        return float(s.get("r", 0.05))

    @property
    def grip_half_width(self) -> float:
        """Half the width the thumb and index close on, along the hand's lateral axis."""
        s = self.size
        if self.kind == "box":
            return s["w"] / 2
        if self.kind in ("cylinder", "bottle"):
            return s["r"]
        return s["grip"]

    def grasp_local(self) -> np.ndarray:
        """The grasp point in the object's frame."""
        s = self.size
        if self.kind == "box":
            return np.array([0.0, 0.0, 0.62 * s["h"]])
        if self.kind == "cylinder":
            return np.array([0.0, 0.0, 0.6 * s["h"]])
        if self.kind == "bottle":
            return np.array([0.0, 0.0, 0.5 * s["h"]])
        return np.array(self.extra["grasp"], dtype=np.float64)

    def to_json(self) -> dict[str, object]:
        return {
            "id": self.id,
            "kind": self.kind,
            "colour": list(palette.OBJECT_COLOURS[self.colour]),
            "colour_name": palette.OBJECT_COLOUR_NAMES[self.colour],
            "role": self.role,
            "similar_to_target": self.similar_to_target,
            "behind_path": self.behind_path,
            "mask_value": 2 + self.id,
            "size": {k: round(float(v), 5) for k, v in self.size.items()},
            "rest_pose": [[round(float(x), 6) for x in row] for row in self.pose],
        }


def object_materials(objects: list[ObjectSpec]) -> list[Material]:
    """Append two materials per object (body, and a darker shade for caps and knobs)."""
    mats = list(BASE_MATERIALS)
    for obj in objects:
        obj.material = len(mats)
        base = palette.OBJECT_COLOURS[obj.colour]
        mats.append(Material(base, 2 + obj.id))
        mats.append(Material(tuple(int(c * 0.72) for c in base), 2 + obj.id))
    return mats


def object_primitives(obj: ObjectSpec, pose: np.ndarray) -> list:
    s = obj.size
    m, m2 = obj.material, obj.material + 1
    if obj.kind == "box":
        return [
            Box(
                m,
                pose @ translation(np.array([0, 0, s["h"] / 2])),
                np.array([s["w"] / 2, s["d"] / 2, s["h"] / 2]),
            )
        ]
    if obj.kind == "cylinder":
        return [Cylinder(m, pose @ translation(np.array([0, 0, s["h"] / 2])), s["r"], s["h"] / 2)]
    if obj.kind == "bottle":
        body, neck = s["h"], s["neck"]
        return [
            Cylinder(m, pose @ translation(np.array([0, 0, body / 2])), s["r"], body / 2),
            Cylinder(
                m, pose @ translation(np.array([0, 0, body + neck / 2])), s["r"] * 0.42, neck / 2
            ),
            Cylinder(
                m2, pose @ translation(np.array([0, 0, body + neck + 0.008])), s["r"] * 0.48, 0.008
            ),
        ]
    if obj.kind == "drawer":
        # Local frame: centre of the drawer front's back face; the drawer extends along +y.
        hw, hh, depth = s["half_w"], s["half_h"], s["depth"]
        return [
            Box(
                m2,
                pose @ translation(np.array([0, depth / 2, 0])),
                np.array([hw - 0.01, depth / 2, hh - 0.01]),
            ),
            Box(m, pose @ translation(np.array([0, -0.008, 0])), np.array([hw, 0.008, hh])),
            Box(
                m2,
                pose @ translation(np.array(obj.extra["grasp"])),
                np.array([s["grip"], 0.014, 0.012]),
            ),
        ]
    if obj.kind == "door":
        # Local frame: on the hinge axis at the door's mid-height; the panel extends along +x.
        w, hh = s["width"], s["half_h"]
        g = np.array(obj.extra["grasp"])
        return [
            Box(m, pose @ translation(np.array([w / 2, -0.007, 0])), np.array([w / 2, 0.007, hh])),
            Capsule(
                m2,
                pose[:3, :3] @ (g + np.array([0, 0, -0.03])) + pose[:3, 3],
                pose[:3, :3] @ (g + np.array([0, 0, 0.03])) + pose[:3, 3],
                s["grip"],
            ),
            Box(
                m2,
                pose @ translation(g + np.array([0, 0.015, 0.03])),
                np.array([0.006, 0.015, 0.006]),
            ),
            Box(
                m2,
                pose @ translation(g + np.array([0, 0.015, -0.03])),
                np.array([0.006, 0.015, 0.006]),
            ),
        ]
    raise ValueError(f"unknown object kind {obj.kind!r}")


def static_primitives(rng: np.random.Generator) -> list:
    """Room, desk, shelves, monitor and keyboard, slightly varied per clip."""
    jitter = rng.uniform(-1, 1, 4)
    prims: list = [
        Room(
            (
                MATERIAL_WALL,
                MATERIAL_WALL,
                MATERIAL_WALL,
                MATERIAL_WALL,
                MATERIAL_FLOOR,
                MATERIAL_CEILING,
            ),
            np.array([-1.3 + 0.1 * jitter[0], -2.0, -0.75]),
            np.array([1.5, 0.62, 1.75]),
        ),
        Box(MATERIAL_DESK, translation(np.array([0.0, 0.17, -0.02])), np.array([0.85, 0.44, 0.02])),
    ]
    sx = -0.25 + 0.08 * jitter[1]
    for z in (0.36, 0.64):
        prims.append(
            Box(MATERIAL_SHELF, translation(np.array([sx, 0.52, z])), np.array([0.42, 0.10, 0.012]))
        )
    # a few neutral books on the shelves
    for i in range(2):
        bx = sx - 0.25 + 0.3 * i + 0.03 * jitter[2]
        h = 0.10 + 0.03 * ((i * 7) % 3)
        mat = MATERIAL_CABINET if i % 2 else MATERIAL_DARK
        prims.append(
            Box(
                mat,
                translation(np.array([bx, 0.55, 0.372 + h / 2])),
                np.array([0.03 + 0.01 * (i % 2), 0.07, h / 2]),
            )
        )
    mx = 0.50 + 0.05 * jitter[3]
    prims.append(
        Box(MATERIAL_DARK, translation(np.array([mx, 0.50, 0.21])), np.array([0.26, 0.02, 0.21]))
    )
    prims.append(
        Box(MATERIAL_DARK, translation(np.array([-0.52, 0.02, 0.01])), np.array([0.20, 0.07, 0.01]))
    )
    return prims


def drawer_cabinet(obj_id: int, colour: int) -> tuple[list, ObjectSpec, np.ndarray]:
    """A drawer unit on the right of the desk; returns (static prims, drawer spec, rail axis)."""
    centre = np.array([0.36, 0.30, 0.13])
    half = np.array([0.15, 0.16, 0.13])
    front_y = centre[1] - half[1]
    static = [Box(MATERIAL_CABINET, translation(centre), half)]
    spec = ObjectSpec(
        id=obj_id,
        kind="drawer",
        colour=colour,
        size={"half_w": 0.13, "half_h": 0.06, "depth": 0.28, "grip": 0.015, "travel": 0.16},
        pose=translation(np.array([centre[0], front_y, 0.15])),
        role="target",
        extra={"grasp": [0.0, -0.016 - 0.014, 0.0], "rail": [0.0, -1.0, 0.0]},
    )
    spec.extra["closed_pose"] = spec.pose.copy()
    return static, spec, np.array([0.0, -1.0, 0.0])


def door_cabinet(obj_id: int, colour: int) -> tuple[list, ObjectSpec, np.ndarray]:
    """A cupboard with a door hinged on its left edge; returns (static prims, door, hinge point)."""
    centre = np.array([0.04, 0.40, 0.17])
    half = np.array([0.20, 0.15, 0.17])
    front_y = centre[1] - half[1]
    static = [Box(MATERIAL_CABINET, translation(centre), half)]
    hinge = np.array([centre[0] - half[0] + 0.01, front_y, 0.0])
    width = 2 * half[0] - 0.02
    spec = ObjectSpec(
        id=obj_id,
        kind="door",
        colour=colour,
        size={"width": width, "half_h": half[2] - 0.015, "grip": 0.0095},
        pose=rigid(rot_z(0.0), np.array([hinge[0], hinge[1], centre[2]])),
        role="target",
        extra={"grasp": [width - 0.045, -0.044, 0.0]},
    )
    return static, spec, hinge
