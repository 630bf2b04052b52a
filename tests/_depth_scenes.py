"""A small analytic depth renderer for the egomotion tests and benchmark (NumPy ray casting).

The scene is a room corner (floor, front wall, side walls), a desk, and a few boxes on it, in a
world frame with OpenCV axes (x right, y down, z forward), metres. Optional spheres stand in for a
hand. Depth is the z of the first hit in camera coordinates; a noise model imitates a D435i:
z-squared Gaussian noise, millimetre quantisation, random holes and dropouts at occlusion edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Planes n . x = d, with n pointing into the room.
_PLANES = (
    (np.array([0.0, -1.0, 0.0]), -1.5),  # floor at y = 1.5
    (np.array([0.0, 0.0, -1.0]), -1.6),  # front wall at z = 1.6
    (np.array([-1.0, 0.0, 0.0]), -1.0),  # right wall at x = 1.0
    (np.array([1.0, 0.0, 0.0]), -1.4),  # left wall at x = -1.4
    (np.array([0.0, 0.0, 1.0]), -1.5),  # back wall at z = -1.5
    (np.array([0.0, 1.0, 0.0]), -1.2),  # ceiling at y = -1.2
)
# Axis-aligned boxes (min corner, max corner): the desk top and objects on it.
_BOXES = (
    (np.array([-0.7, 0.75, 0.35]), np.array([0.7, 0.8, 1.1])),
    (np.array([-0.35, 0.55, 0.6]), np.array([-0.15, 0.75, 0.8])),
    (np.array([0.1, 0.65, 0.45]), np.array([0.3, 0.75, 0.62])),
    (np.array([0.5, 0.35, 0.85]), np.array([0.68, 0.75, 1.05])),
    (np.array([0.75, 0.2, 0.2]), np.array([1.0, 1.5, 0.6])),  # a cabinet against the right wall
)

# A view that constrains translation weakly along x: the desk top and the front wall (their
# intersection runs along x) and one small box, as in a DeskTIL clip looking at a desk corner.
DESK_AND_WALL = (
    (_PLANES[1],),
    (_BOXES[0], (np.array([0.05, 0.6, 0.9]), np.array([0.12, 0.75, 0.97]))),
)


@dataclass(frozen=True)
class Noise:
    """D435i-like depth noise. sigma_z = k_z2 * z^2 (metres); values are rounded to unit_m."""

    k_z2: float = 0.003
    unit_m: float = 0.001
    hole_rate: float = 0.01
    edge_dropout: float = 0.5
    max_range_m: float = 4.0


def default_intrinsics(width: int, height: int) -> np.ndarray:
    """(fx, fy, cx, cy) of a roughly 67-degree horizontal field of view."""
    f = 0.75 * width
    return np.array([f, f, (width - 1) / 2.0, (height - 1) / 2.0], dtype=np.float64)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=np.float64)


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=np.float64)


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=np.float64)


def make_pose(rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = trans
    return t


def base_camera_pose() -> np.ndarray:
    """Camera to world: 0.75 m above the desk top, pitched 40 degrees down and turned 25 degrees
    right, so that faces of every orientation are in view (x, y and z all constrained)."""
    return make_pose(rot_y(np.deg2rad(25.0)) @ rot_x(np.deg2rad(-40.0)), np.array([-0.2, 0.0, 0.0]))


def render_depth(
    cam_to_world: np.ndarray,
    width: int,
    height: int,
    intrinsics: np.ndarray | None = None,
    spheres: tuple[tuple[np.ndarray, float], ...] = (),
    noise: Noise | None = None,
    rng: np.random.Generator | None = None,
    planes: tuple = _PLANES,
    boxes: tuple = _BOXES,
) -> tuple[np.ndarray, np.ndarray]:
    """Depth [H, W] float32 metres (0 = no reading) and a label map (-1 none, 0 room, 1 sphere).

    planes and boxes replace the default room (see DESK_AND_WALL)."""
    k = default_intrinsics(width, height) if intrinsics is None else np.asarray(intrinsics)
    fx, fy, cx, cy = k
    uu, vv = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    rays_c = np.stack([(uu - cx) / fx, (vv - cy) / fy, np.ones_like(uu)], axis=-1)
    rot, org = cam_to_world[:3, :3], cam_to_world[:3, 3]
    d = rays_c @ rot.T  # world directions scaled so that the camera-frame z is 1: t is depth
    best = np.full((height, width), np.inf)
    label = np.full((height, width), -1, dtype=np.int32)
    with np.errstate(divide="ignore", invalid="ignore"):
        for n, dist in planes:
            denom = d @ n
            t = (dist - n @ org) / denom
            t = np.where((t > 1e-6) & np.isfinite(t), t, np.inf)
            hit = t < best
            best = np.where(hit, t, best)
            label[hit] = 0
        for lo, hi in boxes:
            t1 = (lo - org) / d
            t2 = (hi - org) / d
            tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
            tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
            ok = (tmax >= tmin) & (tmax > 1e-6)
            t = np.where(ok, np.where(tmin > 1e-6, tmin, tmax), np.inf)
            hit = t < best
            best = np.where(hit, t, best)
            label[hit] = 0
        for centre, radius in spheres:
            oc = org - np.asarray(centre, dtype=np.float64)
            a = np.sum(d * d, axis=-1)
            b = 2.0 * (d @ oc)
            c = oc @ oc - radius * radius
            disc = b * b - 4 * a * c
            t = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2 * a)
            t = np.where((disc >= 0) & (t > 1e-6), t, np.inf)
            hit = t < best
            best = np.where(hit, t, best)
            label[hit] = 1
    depth = np.where(np.isfinite(best), best, 0.0)
    if noise is not None:
        rng = np.random.default_rng(0) if rng is None else rng
        depth = _apply_noise(depth, noise, rng)
    return depth.astype(np.float32), label


def _apply_noise(depth: np.ndarray, noise: Noise, rng: np.random.Generator) -> np.ndarray:
    valid = (depth > 0) & (depth <= noise.max_range_m)
    z = depth + rng.normal(size=depth.shape) * noise.k_z2 * depth**2
    z = np.round(z / noise.unit_m) * noise.unit_m
    holes = rng.random(depth.shape) < noise.hole_rate
    # Stereo loses the pixels next to an occlusion edge: drop some where the neighbours jump.
    pad = np.pad(depth, 1, mode="edge")
    jump = np.zeros(depth.shape, bool)
    for dy, dx in ((0, 1), (1, 0), (2, 1), (1, 2)):
        jump |= np.abs(pad[dy : dy + depth.shape[0], dx : dx + depth.shape[1]] - depth) > 0.05
    edge_drop = jump & (rng.random(depth.shape) < noise.edge_dropout)
    return np.where(valid & ~holes & ~edge_drop & (z > 0), z, 0.0)


def head_trajectory(num_frames: int, fps: float, seed: int = 0, scale: float = 1.0) -> np.ndarray:
    """Camera-to-world poses [T, 4, 4] of smooth head-like motion around the base pose.

    Each degree of freedom is a sum of two sinusoids with seeded phases: about 10 to 20 cm of sway
    and 10 degrees of yaw at 0.1 to 0.4 Hz, times `scale`.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(num_frames) / fps
    amp_t = np.array([0.12, 0.04, 0.10]) * scale
    amp_r = np.deg2rad(np.array([6.0, 10.0, 3.0])) * scale  # pitch, yaw, roll
    freqs = rng.uniform(0.1, 0.4, size=(6, 2))
    phase = rng.uniform(0, 2 * np.pi, size=(6, 2))

    def wave(k: int) -> np.ndarray:
        w = np.sin(2 * np.pi * freqs[k, 0] * t + phase[k, 0]) + 0.5 * np.sin(
            2 * np.pi * freqs[k, 1] * t + phase[k, 1]
        )
        return w - w[0]  # start at the base pose

    base = base_camera_pose()
    out = np.empty((num_frames, 4, 4))
    for i in range(num_frames):
        trans = np.array([amp_t[j] * wave(j)[i] for j in range(3)])
        r = (
            rot_y(amp_r[1] * wave(4)[i])
            @ base[:3, :3]
            @ rot_x(amp_r[0] * wave(3)[i])
            @ rot_z(amp_r[2] * wave(5)[i])
        )
        out[i] = make_pose(r, trans)
    return out


def relative_to_first(cam_to_world: np.ndarray) -> np.ndarray:
    """poses[t] mapping frame t's camera into frame 0's (DESIGN.md section 3)."""
    inv0 = np.linalg.inv(cam_to_world[0])
    return np.einsum("ij,tjk->tik", inv0, cam_to_world)


def render_sequence(
    num_frames: int,
    width: int,
    height: int,
    fps: float = 30.0,
    seed: int = 0,
    noise: Noise | None = None,
    scale: float = 1.0,
    scene: tuple | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth stack [T, H, W] float32, true poses [T, 4, 4] (frame t -> frame 0), intrinsics [4].

    scene: (planes, boxes) in place of the default room, e.g. DESK_AND_WALL."""
    extra = {} if scene is None else {"planes": scene[0], "boxes": scene[1]}
    traj = head_trajectory(num_frames, fps, seed=seed, scale=scale)
    rng = np.random.default_rng(seed + 1)
    k = default_intrinsics(width, height)
    depths = np.stack(
        [
            render_depth(traj[i], width, height, k, noise=noise, rng=rng, **extra)[0]
            for i in range(num_frames)
        ]
    )
    return depths, relative_to_first(traj), k


def pose_errors(est: np.ndarray, true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame translation error (m) and rotation error (degrees) of est against true poses."""
    err = np.einsum("tji,tjk->tik", true[:, :3, :3], est[:, :3, :3]).astype(np.float64)
    # atan2 of the skew part's norm and the trace stays accurate for tiny angles (arccos does not).
    skew = np.stack(
        [err[:, 2, 1] - err[:, 1, 2], err[:, 0, 2] - err[:, 2, 0], err[:, 1, 0] - err[:, 0, 1]], 1
    )
    ang = np.arctan2(np.linalg.norm(skew, axis=1), np.trace(err, axis1=1, axis2=2) - 1.0)
    return np.linalg.norm(est[:, :3, 3] - true[:, :3, 3], axis=1), np.degrees(ang)
