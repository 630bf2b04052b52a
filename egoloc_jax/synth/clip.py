"""One synthetic clip: render a plan into a Clip and its GroundTruth, and write both."""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from egoloc_jax.io.types import Annotations, Clip, ClipMeta, HandFrame, Intrinsics
from egoloc_jax.synth._malloc import keep_freed_memory
from egoloc_jax.synth.hand import HandPose, hand_geometry
from egoloc_jax.synth.plan import (
    CLUTTER_LEVELS,
    PRESETS,
    RARE_CASE_PROBABILITY,
    Plan,
    make_plan,
)
from egoloc_jax.synth.render import Frame, Renderer
from egoloc_jax.synth.scene import MATERIAL_SKIN, object_materials, object_primitives
from egoloc_jax.synth.sensor import (
    AMBIENT,
    DEPTH_MAX_M,
    DEPTH_MIN_M,
    DEPTH_NOISE_K,
    LIGHT_WORLD,
    NoiseBank,
    d435i_intrinsics,
    sense_depth,
    sense_rgb,
    shade,
)

__all__ = [
    "GT_FORMAT",
    "GroundTruth",
    "SynthScene",
    "clip_rng",
    "generate_clip",
    "read_ground_truth",
    "resolve_clutter",
    "write_synthetic_clip",
]

GT_FORMAT = "egoloc-synth-gt/1"
_PRESET_KEY = {"desktil": 1, "manitil": 2}
BLUR_SAMPLES = 3


@dataclass(frozen=True)
class GroundTruth:
    """Exact ground truth of a synthetic clip (the `gt/` folder). Only evaluation and checks read it.

    poses [T,4,4] float64: frame t camera -> frame 0 camera (OpenCV axes), poses[0] = I.
    wrist_cam / wrist_global [T,3]: the 3D wrist in frame t's camera and in frame 0's.
    in_contact [T] bool, touched_object [T] int (-1 none). masks uint8 [T,H,W]: 0 static scene,
    1 hand and forearm, 2 + k object k. objects: objects.json rows. info: info.json.
    thumb_tip_cam / index_tip_cam [T,3] (in memory only) and object_poses [K,T,4,4] in frame 0's
    camera coordinates (gt/object_poses.npy) complete the picture for checks.
    """

    poses: np.ndarray
    wrist_cam: np.ndarray
    wrist_global: np.ndarray
    in_contact: np.ndarray
    touched_object: np.ndarray
    masks: np.ndarray
    objects: list[dict[str, Any]]
    info: dict[str, Any]
    thumb_tip_cam: np.ndarray | None = None
    index_tip_cam: np.ndarray | None = None
    object_poses: np.ndarray | None = None  # [K, T, 4, 4] object k -> frame 0 camera


def clip_rng(seed: int, preset: str, index: int) -> np.random.Generator:
    """The clip's generator: a pure function of (seed, preset, index), whatever the worker."""
    return np.random.default_rng(
        np.random.SeedSequence(seed, spawn_key=(_PRESET_KEY[preset], index))
    )


def resolve_clutter(clutter: str | None, index: int) -> str:
    """None or "mixed" cycles low, mid, high over clip indices, so a corpus holds every level."""
    if clutter in (None, "mixed"):
        return CLUTTER_LEVELS[index % len(CLUTTER_LEVELS)]
    if clutter not in CLUTTER_LEVELS:
        raise ValueError(f"clutter must be low, mid, high or mixed, got {clutter!r}")
    return clutter


class SynthScene:
    """A plan bound to a camera: renders any frame (clean buffers) and its sensor images."""

    def __init__(self, plan: Plan, size: tuple[int, int]) -> None:
        self.plan = plan
        self.width, self.height = size
        self.intrinsics: Intrinsics = d435i_intrinsics(self.width, self.height)
        self.renderer = Renderer(
            self.intrinsics, self.width, self.height, light_world=LIGHT_WORLD, ambient=AMBIENT
        )
        self.materials = object_materials(plan.objects)
        if len(self.materials) > 256:
            raise ValueError(f"{len(self.materials)} materials: at most 256 fit a uint8 buffer")
        # 256-entry uint8 tables, so cv2.LUT can map the material buffer.
        albedo = np.zeros((256, 3), np.uint8)
        albedo[: len(self.materials)] = [m.albedo for m in self.materials]
        self.albedo_lut = [np.ascontiguousarray(albedo[:, c]) for c in range(3)]
        self.mask_lut = np.zeros(256, np.uint8)
        self.mask_lut[: len(self.materials)] = [m.mask for m in self.materials]
        self.dark_lut = np.zeros(256, np.uint8)
        self.dark_lut[: len(self.materials)] = [m.dark for m in self.materials]

    def hand(self, hand_pose, elbow, aperture: float, grip: float, depth: float):
        return hand_geometry(
            HandPose(hand_pose, elbow, float(aperture), float(grip), float(depth)),
            MATERIAL_SKIN,
            scale=self.plan.hand_scale,
        )

    def primitives(self, t: int) -> list:
        p = self.plan
        prims = list(p.static)
        for obj in p.objects:
            prims += object_primitives(obj, p.object_poses[obj.id, t])
        prims += self.hand(
            p.hand_pose[t], p.elbow[t], p.aperture[t], p.grip[t], p.grasp_depth[t]
        ).prims
        return prims

    def render(self, t: int) -> tuple[Frame, np.ndarray]:
        """Clean buffers of frame t and its world-to-camera transform."""
        w2c = np.linalg.inv(self.plan.cam_to_world[t])
        return self.renderer.render(self.primitives(t), w2c), w2c

    def render_blurred(self, t: int, vignette: np.ndarray) -> np.ndarray:
        """Shaded RGB averaged over sub-frames between t-1 and t (an exposure of most a frame)."""
        acc = None
        p = self.plan
        for k in range(BLUR_SAMPLES):
            a = 1.0 - k / BLUR_SAMPLES * 0.6
            t0 = max(t - 1, 0)

            def lerp(x, a=a, t0=t0):
                return (1 - a) * x[t0] + a * x[t]

            cam = _blend_pose(p.cam_to_world[t0], p.cam_to_world[t], a)
            prims = list(p.static)
            for obj in p.objects:
                prims += object_primitives(
                    obj, _blend_pose(p.object_poses[obj.id, t0], p.object_poses[obj.id, t], a)
                )
            prims += self.hand(
                _blend_pose(p.hand_pose[t0], p.hand_pose[t], a),
                lerp(p.elbow),
                lerp(p.aperture),
                lerp(p.grip),
                lerp(p.grasp_depth),
            ).prims
            w2c = np.linalg.inv(cam)
            img = shade(self.renderer.render(prims, w2c), self.albedo_lut, vignette)
            acc = img if acc is None else acc + img
        return acc / BLUR_SAMPLES


def _blend_pose(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    if w >= 1.0:
        return b
    out = (1 - w) * a + w * b
    u, _, vt = np.linalg.svd(out[:3, :3])
    out[:3, :3] = u @ vt
    return out


def _project(k: Intrinsics, p: np.ndarray) -> np.ndarray:
    return np.array([k.fx * p[0] / p[2] + k.cx, k.fy * p[1] / p[2] + k.cy])


def _in_image(uv: np.ndarray, z: float, w: int, h: int) -> bool:
    return z > 0.05 and 0.0 <= uv[0] <= w - 1 and 0.0 <= uv[1] <= h - 1


def generate_clip(
    preset: str,
    index: int,
    seed: int,
    *,
    clutter: str | None = None,
    size: tuple[int, int] = (424, 240),
    hand_noise_px: float = 0.0,
    motion_blur: bool = False,
    task_kind: str | None = None,
    rare: str | None = None,
) -> tuple[Clip, GroundTruth]:
    """Render clip `index` of a corpus drawn with `seed`. The same arguments give the same bytes.

    `task_kind` and `rare` force a manitil task kind or a rare case (otherwise drawn).
    """
    import cv2

    keep_freed_memory()
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    width, height = int(size[0]), int(size[1])
    if width < 32 or height < 32:
        raise ValueError(f"size must be at least 32x32, got {width}x{height}")
    level = resolve_clutter(clutter, index)
    rng = clip_rng(seed, preset, index)
    plan = make_plan(preset, rng, clutter=level, task_kind=task_kind, rare=rare)
    scene = SynthScene(plan, (width, height))
    k = scene.intrinsics
    n = plan.num_frames
    bank = NoiseBank(rng, width, height)
    rgb = np.empty((n, height, width, 3), np.uint8)
    depth = np.empty((n, height, width), np.float32)
    masks = np.empty((n, height, width), np.uint8)
    cam0_inv = np.linalg.inv(plan.cam_to_world[0])
    poses = np.empty((n, 4, 4))
    wrist_cam = np.empty((n, 3))
    thumb_cam = np.empty((n, 3))
    index_cam = np.empty((n, 3))
    hands: list[HandFrame] = []
    noise = rng.normal(0.0, 1.0, (n, 10)) * float(hand_noise_px)
    for t in range(n):
        frame, w2c = scene.render(t)
        linear = (
            scene.render_blurred(t, bank.vignette)
            if motion_blur
            else shade(frame, scene.albedo_lut, bank.vignette)
        )
        rgb[t] = sense_rgb(linear, bank)
        depth[t] = sense_depth(frame.z, cv2.LUT(frame.material, scene.dark_lut) > 0, bank)
        masks[t] = cv2.LUT(frame.material, scene.mask_lut)
        poses[t] = cam0_inv @ plan.cam_to_world[t]
        geo = scene.hand(
            plan.hand_pose[t], plan.elbow[t], plan.aperture[t], plan.grip[t], plan.grasp_depth[t]
        )
        to_cam = w2c[:3, :3], w2c[:3, 3]
        wrist_cam[t] = to_cam[0] @ geo.wrist + to_cam[1]
        thumb_cam[t] = to_cam[0] @ geo.thumb_tip + to_cam[1]
        index_cam[t] = to_cam[0] @ geo.index_tip + to_cam[1]
        ext = geo.extent_points @ to_cam[0].T + to_cam[1]
        hands.append(
            _hand_frame(
                t,
                k,
                width,
                height,
                wrist_cam[t],
                thumb_cam[t],
                index_cam[t],
                ext,
                geo.extent_radii,
                noise[t],
            )
        )
    wrist_global = np.einsum("tij,tj->ti", poses[:, :3, :3], wrist_cam) + poses[:, :3, 3]
    info = _info(
        plan, seed, index, (width, height), hand_noise_px, motion_blur, wrist_global, hands, rare
    )
    objects = []
    for obj in plan.objects:
        row = obj.to_json()
        row["rest_pose"] = [[round(float(x), 6) for x in r] for r in plan.object_poses[obj.id, 0]]
        objects.append(row)
    gt = GroundTruth(
        poses=poses,
        wrist_cam=wrist_cam,
        wrist_global=wrist_global,
        in_contact=plan.in_contact,
        touched_object=plan.touched_object,
        masks=masks,
        objects=objects,
        info=info,
        thumb_tip_cam=thumb_cam,
        index_tip_cam=index_cam,
        object_poses=np.einsum("ij,ktjl->ktil", cam0_inv, plan.object_poses),
    )
    meta = ClipMeta(
        fps=plan.fps,
        width=width,
        height=height,
        num_frames=n,
        intrinsics=k,
        depth_unit_m=0.001,
        source=f"synthetic:{preset}",
    )
    annotations = Annotations(
        contact=tuple(sorted(it.contact for it in plan.interactions)),
        separation=tuple(sorted(it.separation for it in plan.interactions)),
    )
    clip = Clip(
        name=f"{preset}_{index:05d}",
        meta=meta,
        rgb=rgb,
        depth=depth,
        hands=tuple(hands),
        annotations=annotations,
    )
    return clip, gt


def _hand_frame(t, k, w, h, wrist, thumb, index, ext, radii, noise) -> HandFrame:
    def point(p, dn) -> tuple[float, float] | None:
        if p[2] <= 0.05:
            return None
        uv = _project(k, p)
        if not _in_image(uv, p[2], w, h):
            return None
        uv = uv + dn
        return (float(uv[0]), float(uv[1]))

    bbox = None
    front = ext[:, 2] > 0.05
    if front.any():
        e = ext[front]
        r = radii[front]
        u = k.fx * e[:, 0] / e[:, 2] + k.cx
        v = k.fy * e[:, 1] / e[:, 2] + k.cy
        rp = k.fx * r / e[:, 2]
        x0, x1 = float((u - rp).min()), float((u + rp).max())
        y0, y1 = float((v - rp).min()), float((v + rp).max())
        x0, y0 = x0 + noise[6], y0 + noise[7]
        x1, y1 = x1 + noise[8], y1 + noise[9]
        cx0, cy0 = max(x0, 0.0), max(y0, 0.0)
        cx1, cy1 = min(x1, w - 1.0), min(y1, h - 1.0)
        if cx1 > cx0 and cy1 > cy0:
            bbox = (cx0, cy0, cx1, cy1)
    wrist_uv = point(wrist, noise[0:2])
    visible = bbox is not None or wrist_uv is not None
    return HandFrame(
        t=t,
        wrist=wrist_uv,
        bbox=bbox,
        thumb_tip=point(thumb, noise[2:4]),
        index_tip=point(index, noise[4:6]),
        score=1.0 if visible else 0.0,
    )


def _speed(wrist_global: np.ndarray, fps: float) -> np.ndarray:
    """V_t = ||H_{t+1} - H_t|| * fps with V_{N-1} = V_{N-2} (DESIGN.md section 1)."""
    v = np.linalg.norm(np.diff(wrist_global, axis=0), axis=1) * fps
    return np.append(v, v[-1])


def _local_minima(v: np.ndarray) -> np.ndarray:
    inner = np.nonzero((v[1:-1] < v[:-2]) & (v[1:-1] <= v[2:]))[0] + 1
    return inner


def _info(
    plan: Plan, seed, index, size, hand_noise_px, motion_blur, wrist_global, hands, rare_forced
) -> dict[str, Any]:
    v = _speed(wrist_global, plan.fps)
    minima = _local_minima(v)
    offsets = []
    for it in plan.interactions:
        for event, frame in (("contact", it.contact), ("separation", it.separation)):
            if len(minima):
                m = int(minima[np.argmin(np.abs(minima - frame))])
                offsets.append(
                    {"event": event, "frame": frame, "speed_minimum": m, "offset": m - frame}
                )
            else:
                offsets.append(
                    {"event": event, "frame": frame, "speed_minimum": None, "offset": None}
                )
    w, h = size
    partly = False
    gone = False
    for hf in hands:
        if hf.bbox is None:
            gone = True
    # Partly out: the palm-and-fingers box touches the image border (it was clipped).
    for hf in hands:
        if hf.bbox is not None:
            x0, y0, x1, y1 = hf.bbox
            if x0 <= 0.0 or y0 <= 0.0 or x1 >= w - 1.0 or y1 >= h - 1.0:
                partly = True
    return {
        "format": GT_FORMAT,
        "preset": plan.preset,
        "task_kind": plan.task_kind,
        "clutter": plan.clutter,
        "seed": int(seed),
        "index": int(index),
        "fps": plan.fps,
        "num_frames": plan.num_frames,
        "size": [w, h],
        "hand_noise_px": float(hand_noise_px),
        "motion_blur": bool(motion_blur),
        "rare_case_drawn": plan.rare_drawn,
        "rare_case_forced": rare_forced is not None,
        "rare_case_probability": dict(RARE_CASE_PROBABILITY),
        "rare": {
            "monotonic_speed": bool(len(minima) == 0),
            "hand_partly_out_of_view": partly,
            "hand_leaves_frame": gone,
        },
        "speed_minimum_offsets": offsets,
        "interactions": [
            {
                "kind": it.kind,
                "object": it.object_id,
                "contact": it.contact,
                "separation": it.separation,
            }
            for it in plan.interactions
        ],
        "depth_model": {
            "sigma_k_per_m": DEPTH_NOISE_K,
            "min_m": DEPTH_MIN_M,
            "max_m": DEPTH_MAX_M,
            "unit_m": 0.001,
        },
        "hand_scale": plan.hand_scale,
    }


def _write_npz(path: Path, **arrays: np.ndarray) -> None:
    """A deflated .npz with fixed timestamps: np.savez stamps the current time into the zip."""
    tmp = path.with_name(path.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, arr in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(arr), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buf.getvalue(), compresslevel=1)
    tmp.replace(path)


def _save_npy(path: Path, arr: np.ndarray) -> None:
    with open(path, "wb") as f:
        np.lib.format.write_array(f, np.ascontiguousarray(arr), allow_pickle=False)


def write_synthetic_clip(clip: Clip, gt: GroundTruth, folder: str | Path) -> Path:
    """Write the clip folder (format v1) plus its `gt/` folder; meta.json is written last."""
    from egoloc_jax.io.writer import write_clip, write_json_atomic

    out = Path(folder)
    g = out / "gt"
    g.mkdir(parents=True, exist_ok=True)
    _save_npy(g / "poses.npy", gt.poses.astype(np.float64))
    _save_npy(g / "wrist_cam.npy", gt.wrist_cam.astype(np.float64))
    _save_npy(g / "wrist_global.npy", gt.wrist_global.astype(np.float64))
    _save_npy(g / "in_contact.npy", gt.in_contact.astype(bool))
    _save_npy(g / "touched_object.npy", gt.touched_object.astype(np.int64))
    if gt.object_poses is not None:
        _save_npy(g / "object_poses.npy", gt.object_poses.astype(np.float64))
    _write_npz(g / "masks.npz", masks=gt.masks)
    write_json_atomic(g / "objects.json", {"format": GT_FORMAT, "objects": gt.objects})
    write_json_atomic(g / "info.json", gt.info)
    return write_clip(clip, out)


def read_ground_truth(folder: str | Path) -> GroundTruth:
    """Read a clip folder's `gt/` back (for checks and evaluation only)."""
    g = Path(folder) / "gt"
    with np.load(g / "masks.npz") as z:
        masks = z["masks"]
    return GroundTruth(
        poses=np.load(g / "poses.npy"),
        wrist_cam=np.load(g / "wrist_cam.npy"),
        wrist_global=np.load(g / "wrist_global.npy"),
        in_contact=np.load(g / "in_contact.npy"),
        touched_object=np.load(g / "touched_object.npy"),
        masks=masks,
        objects=json.loads((g / "objects.json").read_text())["objects"],
        info=json.loads((g / "info.json").read_text()),
        object_poses=np.load(g / "object_poses.npy") if (g / "object_poses.npy").exists() else None,
    )
