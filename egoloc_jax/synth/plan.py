"""Scripts of a clip: where every object, the hand and the camera are at every frame.

A plan is built in continuous time from minimum-jerk submovements, then sampled at the frame
times. Every interaction runs reach, contact, carry or manipulate in place, release, retreat.
Contact and separation are frame indices fixed while planning: fingertips close so that they touch
the object exactly at the contact frame, and the object moves rigidly with the hand over
[contact, separation). The hand's speed minimum falls near each event but, as with real hands, a
random few frames away from it (the realised offsets are measured later from the trajectory).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from egoloc_jax.synth import palette
from egoloc_jax.synth.geometry import apply, look_at, rigid, rot_axis, rot_x, rot_y, rot_z
from egoloc_jax.synth.hand import grasp_point
from egoloc_jax.synth.motion import Path, min_jerk
from egoloc_jax.synth.scene import (
    DESK_REGION,
    ObjectSpec,
    door_cabinet,
    drawer_cabinet,
    static_primitives,
)

__all__ = [
    "CLUTTER_LEVELS",
    "PRESETS",
    "RARE_CASE_PROBABILITY",
    "TASK_KINDS",
    "Interaction",
    "Plan",
    "draw_rare_case",
    "make_plan",
]

PRESETS = {
    "desktil": {"fps": 5.0, "seconds": 6.0, "max_offset": 2, "close_frames": 2},
    "manitil": {"fps": 30.0, "seconds": (10.0, 40.0), "max_offset": 4, "close_frames": 8},
}
TASK_KINDS = ("pick_and_place", "pour", "drawer", "door")
CLUTTER_LEVELS = ("low", "mid", "high")
# Probability with which a clip is drawn as each rare case (at most one per clip). The flags in
# gt/info.json are measured from the ground truth, so they also report a case that arose unplanned.
RARE_CASE_PROBABILITY = {
    "monotonic_speed": 0.04,  # desktil only: a pushing sweep that keeps accelerating
    "hand_partly_out_of_view": 0.05,  # the head looks aside so the hand works at the image edge
    "hand_leaves_frame": 0.05,  # the hand drops out of view after (or between) interactions
}

SHOULDER = np.array([0.24, -0.52, -0.02])
REST = np.array([0.13, -0.10, 0.085])
LAP = np.array([0.32, -0.42, -0.16])
PITCH = math.radians(4.0)
ELBOW_OFFSET = np.array([0.03, -0.26, -0.10])  # in yaw-only hand axes
YAW_OFFSET = math.radians(30.0)
EYE = np.array([0.03, -0.47, 0.43])
LOOK = np.array([0.03, 0.15, 0.0])
GRIP_REST = 0.03


@dataclass
class Interaction:
    kind: str
    object_id: int
    contact: int
    separation: int
    approach_end: float  # seconds: when the reach's last submovement ends
    release_end: float  # seconds: when the motion into the release pose ends


@dataclass
class Plan:
    preset: str
    task_kind: str
    clutter: str
    fps: float
    num_frames: int
    objects: list[ObjectSpec]
    static: list
    cam_to_world: np.ndarray  # [T, 4, 4]
    hand_pose: np.ndarray  # [T, 4, 4]
    elbow: np.ndarray  # [T, 3]
    aperture: np.ndarray  # [T]
    grip: np.ndarray  # [T]
    grasp_depth: np.ndarray  # [T]
    object_poses: np.ndarray  # [K, T, 4, 4]
    interactions: list[Interaction]
    rare_drawn: str | None
    hand_scale: float
    extras: dict[str, object] = field(default_factory=dict)

    @property
    def in_contact(self) -> np.ndarray:
        out = np.zeros(self.num_frames, bool)
        for it in self.interactions:
            out[it.contact : it.separation] = True
        return out

    @property
    def touched_object(self) -> np.ndarray:
        out = np.full(self.num_frames, -1, np.int64)
        for it in self.interactions:
            out[it.contact : it.separation] = it.object_id
        return out


def hand_rotation(yaw: float) -> np.ndarray:
    return rot_z(yaw) @ rot_x(-PITCH)


def yaw_towards(point: np.ndarray) -> float:
    """Hand yaw for a grasp at `point`: fingers pointing left of the reach direction, so that
    the thumb closes on the face nearest the camera and the forearm comes in from the right."""
    d = point - SHOULDER
    return math.atan2(-d[0], d[1]) + YAW_OFFSET


def _tilt(alpha: float, scale: float, depth: float) -> np.ndarray:
    """Rotation in hand coordinates about the forward axis through the grasp point."""
    g = grasp_point(depth, scale)
    return rigid(rot_y(alpha), g - rot_y(alpha) @ g)


class _Builder:
    """Accumulates submovements, events and attachments in continuous time."""

    def __init__(self, rng: np.random.Generator, preset: str, scale: float, tremor: bool) -> None:
        self.rng = rng
        self.tremor = tremor
        self.initial_poses: dict[int, np.ndarray] = {}
        self.cfg = PRESETS[preset]
        self.fps = self.cfg["fps"]
        self.scale = scale
        start = REST + rng.uniform(-0.02, 0.02, 3)
        self.pos = Path(start)
        self.yaw = Path(yaw_towards(start + np.array([-0.05, 0.2, 0])))
        self.tilt = Path(0.0)
        self.interactions: list[Interaction] = []
        self.grip_keys: list[tuple[float, float, float]] = [(0.0, GRIP_REST, 0.03)]
        self.hinge_windows: list[tuple[int, int, float, np.ndarray, np.ndarray]] = []
        self.focus = Path(LOOK.copy())
        self.slow = 1.0 if preset == "desktil" else 1.25

    def grip_at(self, times: np.ndarray) -> np.ndarray:
        keys = sorted(self.grip_keys)
        return np.interp(times, [k[0] for k in keys], [k[1] for k in keys])

    def depth_at(self, times: np.ndarray) -> np.ndarray:
        keys = sorted(self.grip_keys)
        return np.interp(times, [k[0] for k in keys], [k[2] for k in keys])

    def u(self, lo: float, hi: float) -> float:
        return float(self.rng.uniform(lo, hi))

    def frame_at(self, t: float) -> int:
        return round(t * self.fps)

    def offset(self) -> int:
        m = self.cfg["max_offset"]
        return int(self.rng.integers(-m // 2, m + 1))

    # -- phases --------------------------------------------------------------------------------
    def reach(
        self, t0: float, grasp: np.ndarray, yaw: float, depth: float
    ) -> tuple[float, np.ndarray]:
        rot = hand_rotation(yaw)
        wrist = grasp - rot @ grasp_point(depth, self.scale)
        fwd = rot[:, 1].copy()
        fwd[2] = 0.0
        fwd /= np.linalg.norm(fwd)
        pre = wrist - fwd * self.u(0.05, 0.08)
        dist = float(np.linalg.norm(pre - self.pos.value))
        d1 = (0.55 + 1.6 * dist) * self.slow * self.u(0.9, 1.15)
        self.pos.move_to(t0, d1, pre)
        self.yaw.move_to(t0, d1 * 0.9, yaw)
        self.focus.move_to(t0, 1.6 * self.slow, grasp)
        t2 = t0 + d1 * self.u(0.62, 0.82)
        d2 = max(self.u(0.45, 0.7) * self.slow, (t0 + d1 - t2) + 0.15)
        end = self.pos.move_to(t2, d2, wrist)
        return end, wrist

    def contact_frame(self, approach_end: float, *, early: bool = True) -> int:
        """The contact frame: a few frames from the approach's end; never before it when the
        object is jointed (the hand must not push a drawer or door off its joint)."""
        if early:
            return max(self.frame_at(approach_end) + self.offset(), 2)
        return max(math.ceil(approach_end * self.fps - 1e-9) + max(self.offset(), 0), 2)

    def release_frame(self, release_end: float, contact: int) -> int:
        return max(self.frame_at(release_end) + self.offset(), contact + 2)

    def retreat(self, t0: float, target: np.ndarray, yaw: float | None = None) -> float:
        dist = float(np.linalg.norm(target - self.pos.value))
        d = (0.6 + 1.4 * dist) * self.slow * self.u(0.9, 1.2)
        # Withdraw along the fingers first, and up: the released object shows a gap at once.
        yaw = self.yaw.value if np.ndim(self.yaw.value) == 0 else float(np.ravel(self.yaw.value)[0])
        fwd = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        back = self.pos.value - 0.05 * fwd + np.array([0.0, 0.0, 0.035])
        self.pos.move_to(t0, d * 0.45, back)
        end = self.pos.move_to(t0 + d * 0.3, d * 0.8, target)
        if yaw is not None:
            self.yaw.move_to(t0 + 0.1, d, yaw)
        return end

    def add(self, kind: str, obj: ObjectSpec, c: int, s: int, a_end: float, r_end: float) -> None:
        self.interactions.append(Interaction(kind, obj.id, c, s, a_end, r_end))

    # -- interactions -------------------------------------------------------------------------
    def pick_and_place(self, t0: float, obj: ObjectSpec, place_xy: np.ndarray) -> float:
        grasp = apply(obj.pose, obj.grasp_local())
        yaw, width, depth = _box_aligned_yaw(obj, yaw_towards(grasp))
        self.grip_keys.append((t0, width, depth))
        a_end, wrist = self.reach(t0, grasp, yaw, depth)
        c = self.contact_frame(a_end)
        t_lift = max(c / self.fps, a_end - 0.15) + self.u(0.0, 0.3) * self.slow
        lift = self.u(0.09, 0.13)
        place_wrist = wrist + np.array(
            [place_xy[0] - obj.pose[0, 3], place_xy[1] - obj.pose[1, 3], 0.0]
        )
        d_up = self.u(0.45, 0.6) * self.slow
        self.pos.move_to(t_lift, d_up, wrist + np.array([0, 0, lift]))
        dist = float(np.linalg.norm(place_wrist - wrist))
        d_mv = (0.5 + 1.5 * dist) * self.slow * self.u(0.9, 1.15)
        t_mv = t_lift + d_up * self.u(0.5, 0.7)
        self.pos.move_to(t_mv, d_mv, place_wrist + np.array([0, 0, lift]))
        self.focus.move_to(t_mv, d_mv * 1.3, place_wrist + np.array([0, 0.1, -0.05]))
        d_dn = self.u(0.5, 0.7) * self.slow
        t_dn = t_mv + d_mv * self.u(0.65, 0.8)
        r_end = self.pos.move_to(t_dn, max(d_dn, t_mv + d_mv - t_dn + 0.15), place_wrist)
        s = self.release_frame(r_end, c)
        self.add("pick_and_place", obj, c, s, a_end, r_end)
        obj.pose = obj.pose.copy()
        obj.pose[:2, 3] = place_xy
        t_ret = max((s - 1) / self.fps + 0.02, s / self.fps + self.u(-0.1, 0.05))
        self.grip_keys.append((s / self.fps + 0.5, width, depth))
        return t_ret

    def pour(self, t0: float, obj: ObjectSpec) -> float:
        grasp = apply(obj.pose, obj.grasp_local())
        yaw = yaw_towards(grasp)
        self.grip_keys.append((t0, obj.grip_half_width, obj.grip_half_width))
        a_end, wrist = self.reach(t0, grasp, yaw, obj.grip_half_width)
        c = self.contact_frame(a_end)
        t_lift = max(c / self.fps, a_end - 0.1) + self.u(0.0, 0.3) * self.slow
        lift = self.u(0.05, 0.08)
        d_up = self.u(0.5, 0.7) * self.slow
        self.pos.move_to(t_lift, d_up, wrist + np.array([0, 0, lift]))
        angle = self.u(1.1, 1.6) * (1 if self.rng.random() < 0.5 else -1)
        t_tilt = t_lift + d_up * self.u(0.6, 0.9)
        d_tilt = self.u(0.8, 1.2) * self.slow
        self.tilt.move_to(t_tilt, d_tilt, angle)
        t_back = t_tilt + d_tilt + self.u(0.4, 1.0) * self.slow
        d_back = self.u(0.8, 1.1) * self.slow
        self.tilt.move_to(t_back, d_back, 0.0)
        t_dn = t_back + d_back + self.u(0.05, 0.2)
        r_end = self.pos.move_to(t_dn, self.u(0.5, 0.7) * self.slow, wrist)
        s = self.release_frame(r_end, c)
        self.add("pour", obj, c, s, a_end, r_end)
        self.grip_keys.append((s / self.fps + 0.5, obj.grip_half_width, self.grip_keys[-1][2]))
        return max((s - 1) / self.fps + 0.02, s / self.fps + self.u(-0.1, 0.05))

    def drawer(self, t0: float, obj: ObjectSpec, rail: np.ndarray, travel: float) -> float:
        grasp = apply(obj.pose, obj.grasp_local())
        self.grip_keys.append((t0, obj.grip_half_width, 0.014))
        a_end, wrist = self.reach(t0, grasp, 0.0, 0.014)
        c = self.contact_frame(a_end, early=False)
        t_pull = max(c / self.fps, a_end) + self.u(0.05, 0.35) * self.slow
        r_end = self.pos.move_to(t_pull, self.u(0.9, 1.4) * self.slow, wrist + rail * travel)
        s = self.release_frame(r_end, c)
        self.add("drawer", obj, c, s, a_end, r_end)
        self.grip_keys.append((s / self.fps + 0.5, obj.grip_half_width, self.grip_keys[-1][2]))
        obj.pose = obj.pose @ rigid(np.eye(3), obj.pose[:3, :3].T @ (rail * travel))
        return max(r_end, (s - 1) / self.fps) + self.u(0.05, 0.3)

    def door(
        self, t0: float, obj: ObjectSpec, hinge: np.ndarray, angle: float, cur: float
    ) -> float:
        grasp = apply(obj.pose, obj.grasp_local())
        self.grip_keys.append((t0, obj.grip_half_width, 0.014))
        a_end, wrist = self.reach(t0, grasp, cur, 0.014)
        c = self.contact_frame(a_end, early=False)
        t_sw = max(c / self.fps, a_end) + self.u(0.05, 0.35) * self.slow
        d_sw = self.u(1.0, 1.5) * self.slow
        # The base paths get the swing's end state; frames in contact are overridden by the exact
        # rotation about the hinge (see _sample), so the hand follows the door's arc.
        turn = rigid(rot_z(angle - cur), hinge - rot_z(angle - cur) @ hinge)
        r_end = self.pos.move_to(t_sw, d_sw, apply(turn, wrist))
        self.yaw.move_to(t_sw, d_sw, angle)
        s = self.release_frame(r_end, c)
        self.add("door", obj, c, s, a_end, r_end)
        self.hinge_windows.append((c, s, t_sw, np.array([t_sw, d_sw, angle - cur]), hinge))
        self.grip_keys.append((s / self.fps + 0.5, obj.grip_half_width, self.grip_keys[-1][2]))
        obj.pose = turn @ obj.pose
        return max(r_end, (s - 1) / self.fps) + self.u(0.05, 0.3)


def _box_aligned_yaw(obj: ObjectSpec, yaw: float) -> tuple[float, float, float]:
    """The hand yaw nearest `yaw` that squares a box to a face; the half-width gripped and the
    half-depth along the hand's forward axis."""
    if obj.kind != "box":
        return yaw, obj.grip_half_width, obj.grip_half_width
    box_yaw = math.atan2(obj.pose[1, 0], obj.pose[0, 0])
    k = round((yaw - box_yaw) / (math.pi / 2))
    w, d = obj.size["w"] / 2, obj.size["d"] / 2
    width, depth = (w, d) if k % 2 == 0 else (d, w)
    return box_yaw + k * math.pi / 2, width, depth


# -- object layout -------------------------------------------------------------------------------
def _random_object(rng: np.random.Generator, obj_id: int, kind: str, colour: int) -> ObjectSpec:
    if kind == "box":
        size = {
            "w": rng.uniform(0.045, 0.07),
            "d": rng.uniform(0.045, 0.075),
            "h": rng.uniform(0.05, 0.09),
        }
    elif kind == "cylinder":
        size = {"r": rng.uniform(0.026, 0.038), "h": rng.uniform(0.07, 0.105)}
    else:
        size = {
            "r": rng.uniform(0.026, 0.034),
            "h": rng.uniform(0.12, 0.16),
            "neck": rng.uniform(0.035, 0.05),
        }
    return ObjectSpec(
        id=obj_id,
        kind=kind,
        colour=colour,
        size={k: float(v) for k, v in size.items()},
        pose=np.eye(4),
    )


def _free_spot(
    rng,
    placed: list[ObjectSpec],
    radius: float,
    *,
    near=None,
    near_r=(0.08, 0.14),
    tries: int = 60,
    keep_out=(),
) -> np.ndarray | None:
    (x0, x1), (y0, y1) = DESK_REGION
    for _ in range(tries):
        if near is None:
            p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        else:
            a = rng.uniform(0, 2 * math.pi)
            p = near + rng.uniform(*near_r) * np.array([math.cos(a), math.sin(a)])
            if not (x0 - 0.05 <= p[0] <= x1 + 0.05 and y0 - 0.03 <= p[1] <= y1 + 0.08):
                continue
        if all(
            np.linalg.norm(p - o.pose[:2, 3]) > radius + o.footprint + 0.025 for o in placed
        ) and all(np.linalg.norm(p - k[:2]) > radius + k[2] for k in keep_out):
            return p
    return None


def _place(obj: ObjectSpec, xy: np.ndarray, yaw: float) -> None:
    obj.pose = rigid(rot_z(yaw), np.array([xy[0], xy[1], 0.0]))


def _pick_colour(rng, used: list[int], like: int | None = None) -> int:
    if like is not None:
        return like
    free = [c for c in range(len(palette.OBJECT_COLOURS)) if c not in used]
    pool = free or list(range(len(palette.OBJECT_COLOURS)))
    return int(rng.choice(pool))


# -- the plan -----------------------------------------------------------------------------------
def draw_rare_case(rng: np.random.Generator, preset: str) -> str | None:
    """The rare case of a clip, or None: the first draw of every plan attempt."""
    draw = rng.random()
    acc = 0.0
    for name, p in RARE_CASE_PROBABILITY.items():
        if name == "monotonic_speed" and preset != "desktil":
            continue
        acc += p
        if draw < acc:
            return name
    return None


def make_plan(
    preset: str,
    rng: np.random.Generator,
    *,
    clutter: str,
    task_kind: str | None = None,
    rare: str | None = None,
) -> Plan:
    """Draw a whole clip's script. `rare` forces a rare case (tests); otherwise it is drawn.

    A drawn timeline that overruns the clip is drawn again from the same generator, so the
    result stays a pure function of the generator's state.
    """
    for _ in range(50):
        try:
            return _make_plan_once(preset, rng, clutter=clutter, task_kind=task_kind, rare=rare)
        except _Retry:
            continue
    raise RuntimeError(f"could not fit a {preset} timeline in 50 draws")


def _make_plan_once(
    preset: str,
    rng: np.random.Generator,
    *,
    clutter: str,
    task_kind: str | None = None,
    rare: str | None = None,
) -> Plan:
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    if clutter not in CLUTTER_LEVELS:
        raise ValueError(f"clutter must be one of {CLUTTER_LEVELS}, got {clutter!r}")
    cfg = PRESETS[preset]
    fps = cfg["fps"]
    drawn = draw_rare_case(rng, preset)
    if rare is None:
        rare = drawn
    if task_kind is None:
        task_kind = "pick_and_place" if preset == "desktil" else str(rng.choice(TASK_KINDS))
    if task_kind not in TASK_KINDS:
        raise ValueError(f"task kind must be one of {TASK_KINDS}, got {task_kind!r}")
    scale = float(rng.uniform(0.93, 1.07))
    static = static_primitives(rng)
    b = _Builder(rng, preset, scale, tremor=task_kind in ("pick_and_place", "pour"))
    objects: list[ObjectSpec] = []
    used_colours: list[int] = []
    # Keep clear (x, y, radius) the desk the resting hand covers in the image, so that a clip
    # does not open on a hand that looks as if it touched something.
    keep_out: list[np.ndarray] = [np.array([REST[0] - 0.03, REST[1] + 0.12, 0.12])]
    targets: list[ObjectSpec] = []

    def new_object(kind: str, colour: int | None = None) -> ObjectSpec:
        c = _pick_colour(rng, used_colours, colour)
        used_colours.append(c)
        o = _random_object(rng, len(objects), kind, c)
        objects.append(o)
        return o

    hinge = rail = None
    if task_kind == "drawer":
        prims, spec, rail = drawer_cabinet(0, _pick_colour(rng, used_colours))
        used_colours.append(spec.colour)
        static += prims
        objects.append(spec)
        targets.append(spec)
        keep_out.append(np.array([0.36, 0.30, 0.24]))
    elif task_kind == "door":
        prims, spec, hinge = door_cabinet(0, _pick_colour(rng, used_colours))
        used_colours.append(spec.colour)
        static += prims
        objects.append(spec)
        targets.append(spec)
        keep_out.append(np.array([0.04, 0.32, 0.32]))
    else:
        n_targets = 1 if preset == "desktil" else int(rng.integers(1, 4))
        for _ in range(n_targets):
            kind = (
                "bottle" if task_kind == "pour" else str(rng.choice(["box", "cylinder", "bottle"]))
            )
            o = new_object(kind)
            xy = _free_spot(rng, objects[:-1], o.footprint, keep_out=keep_out)
            if xy is None:
                objects.pop()
                continue
            _place(o, xy, yaw_towards(np.array([xy[0], xy[1], 0.05])))
            o.role = "target"
            targets.append(o)

    monotonic = rare == "monotonic_speed" and preset == "desktil"
    if monotonic:
        t_end = _plan_push(b, targets[0], rng)
    else:
        t_end = _plan_interactions(
            b,
            preset,
            task_kind,
            targets,
            objects,
            rng,
            rail,
            hinge,
            leave=(rare == "hand_leaves_frame"),
            keep_out=keep_out,
        )
    if preset == "desktil":
        num_frames = round(cfg["seconds"] * fps)
    else:
        lo, hi = cfg["seconds"]
        seconds = min(max(t_end + rng.uniform(0.3, 1.5), lo), hi)
        num_frames = round(seconds * fps)
    for it in b.interactions:
        if it.separation >= num_frames:
            raise _Retry
    times = np.arange(num_frames) / fps
    hand_pose, elbow = _sample_hand(b, times)
    aperture = _aperture(b, num_frames)
    grip = b.grip_at(times)
    grasp_depth = b.depth_at(times)
    object_poses = _object_poses(objects, b, hand_pose, num_frames)
    plan = Plan(
        preset=preset,
        task_kind=task_kind,
        clutter=clutter,
        fps=fps,
        num_frames=num_frames,
        objects=objects,
        static=static,
        cam_to_world=np.zeros((num_frames, 4, 4)),
        hand_pose=hand_pose,
        elbow=elbow,
        aperture=aperture,
        grip=grip,
        grasp_depth=grasp_depth,
        object_poses=object_poses,
        interactions=b.interactions,
        rare_drawn=rare,
        hand_scale=scale,
    )
    plan.cam_to_world = _camera(b, times, rng, aside=(rare == "hand_partly_out_of_view"))
    _add_distractors(plan, rng, clutter, used_colours, keep_out, new_object, targets)
    return plan


class _Retry(Exception):
    """The drawn timeline did not fit the clip; draw again."""


def _plan_interactions(
    b: _Builder,
    preset,
    task_kind,
    targets,
    objects,
    rng,
    rail,
    hinge,
    *,
    leave: bool,
    keep_out=(),
) -> float:
    n = 1 if preset == "desktil" else int(rng.integers(2, 7))
    t = b.u(0.15, 0.6) * b.slow
    drawer_open = bool(rng.random() < 0.4)
    door_angle = 0.0
    if task_kind == "drawer" and drawer_open:
        d = targets[0]
        d.pose = d.pose @ rigid(np.eye(3), rail * d.size["travel"] * 0.8)
    if task_kind == "door" and rng.random() < 0.4:
        door_angle = -b.u(0.8, 1.2)
        turn = rigid(rot_z(door_angle), hinge - rot_z(door_angle) @ hinge)
        targets[0].pose = turn @ targets[0].pose
    b.initial_poses = {o.id: o.pose.copy() for o in objects}
    leave_at = int(rng.integers(0, n)) if leave else -1
    for i in range(n):
        if task_kind == "pick_and_place":
            obj = targets[i % len(targets)]
            others = [o for o in objects if o is not obj]
            xy = _free_spot(
                rng,
                others,
                obj.footprint,
                near=obj.pose[:2, 3],
                near_r=(0.1, 0.22),
                keep_out=keep_out,
            )
            if xy is None:
                xy = _free_spot(rng, others, obj.footprint, keep_out=keep_out)
            if xy is None:
                raise _Retry
            t = b.pick_and_place(t, obj, xy)
        elif task_kind == "pour":
            t = b.pour(t, targets[i % len(targets)])
        elif task_kind == "drawer":
            travel = b.u(0.09, 0.15)
            sign = -1.0 if drawer_open else 1.0
            t = b.drawer(
                t,
                targets[0],
                rail,
                sign * (travel if not drawer_open else _drawer_extent(targets[0], rail)),
            )
            drawer_open = not drawer_open
        else:
            target = 0.0 if door_angle < -0.3 else -b.u(0.8, 1.3)
            t = b.door(t, targets[0], hinge, target, door_angle)
            door_angle = target
        last = i == n - 1
        if i == leave_at:
            end = b.retreat(t, LAP + rng.uniform(-0.03, 0.03, 3))
            t = end + (0.0 if last else b.u(0.6, 1.5) * b.slow)
        elif last:
            t = b.retreat(t, REST + rng.uniform(-0.03, 0.03, 3))
        else:
            mid = REST + np.array([0.0, 0.08, 0.02]) + rng.uniform(-0.03, 0.03, 3)
            t = b.retreat(t, mid) - b.u(0.1, 0.4) * b.slow + b.u(0.0, 0.8) * b.slow
    return t


def _drawer_extent(drawer: ObjectSpec, rail: np.ndarray) -> float:
    """How far the drawer now stands out along its rail (to close it fully)."""
    closed = np.asarray(drawer.extra["closed_pose"])
    return float((drawer.pose[:3, 3] - closed[:3, 3]) @ rail)


def _plan_push(b: _Builder, obj: ObjectSpec, rng) -> float:
    """The monotonic-speed rare case: a sweep at grasp height that never slows.

    The hand accelerates steadily along a straight horizontal line, closes on the object on the
    way, drags it a little, lets go and keeps going: its speed has no minimum at all.
    """
    # Keep the sweep clear of the monitor and shelves: the object stands near the desk's front.
    obj.pose[:2, 3] = [rng.uniform(-0.15, 0.2), rng.uniform(-0.02, 0.08)]
    b.initial_poses = {obj.id: obj.pose.copy()}
    grasp = apply(obj.pose, obj.grasp_local())
    yaw, width, depth = _box_aligned_yaw(obj, yaw_towards(grasp))
    rot = hand_rotation(yaw)
    wrist_c = grasp - rot @ grasp_point(depth, b.scale)
    fwd = rot[:, 1].copy()
    fwd[2] = 0
    fwd /= np.linalg.norm(fwd)
    seconds = PRESETS["desktil"]["seconds"]
    v0, acc = b.u(0.01, 0.02), b.u(0.006, 0.010)
    t_c = b.u(1.6, 2.4)
    c = b.frame_at(t_c)
    t_c = c / b.fps
    s_c = v0 * t_c + 0.5 * acc * t_c**2
    start = wrist_c - fwd * s_c
    b.pos = _PushPath(start, fwd, v0, acc)
    b.yaw = Path(yaw)
    b.grip_keys = [(0.0, width, depth)]
    s = c + int(rng.integers(5, 10))
    b.interactions.append(Interaction("pick_and_place", obj.id, c, s, t_c, s / b.fps))
    return seconds


class _PushPath(Path):
    def __init__(self, start, direction, v0, acc) -> None:
        super().__init__(start)
        self.direction = np.asarray(direction, float)
        self.v0, self.acc = v0, acc

    def __call__(self, t):
        t = np.asarray(t, dtype=np.float64)
        s = self.v0 * t + 0.5 * self.acc * t * t
        return self.start + s[..., None] * self.direction


def _sample_hand(b: _Builder, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pos = b.pos(times)
    depth = b.depth_at(times)
    yaw = b.yaw(times)[:, 0]
    tilt = b.tilt(times)[:, 0]
    # Physiological tremor: sub-millimetre, smooth; absent in the monotonic sweep.
    if b.tremor and not isinstance(b.pos, _PushPath):
        phase = b.rng.uniform(0, 2 * math.pi, (3, 2))
        freq = b.rng.uniform(1.0, 2.2, (3, 2))
        trem = sum(
            0.0004 * np.sin(2 * math.pi * freq[:, k][None, :] * times[:, None] + phase[:, k])
            for k in range(2)
        )
        pos = pos + trem
    poses = np.zeros((len(times), 4, 4))
    elbow = np.zeros((len(times), 3))
    for t in range(len(times)):
        base = rigid(hand_rotation(yaw[t]), pos[t])
        poses[t] = base @ _tilt(tilt[t], b.scale, depth[t]) if tilt[t] else base
        elbow[t] = poses[t][:3, 3] + rot_z(yaw[t]) @ ELBOW_OFFSET
    for c, s, _t_sw, (t0, dur, dangle), hinge in b.hinge_windows:
        grip_pose = poses[c].copy()
        for t in range(c, s):
            a = dangle * float(min_jerk((times[t] - t0) / dur))
            turn = rigid(rot_z(a), hinge - rot_z(a) @ hinge)
            poses[t] = turn @ grip_pose
            elbow[t] = poses[t][:3, 3] + rot_z(yaw[c] + a) @ ELBOW_OFFSET
    return poses, elbow


def _aperture(b: _Builder, num_frames: int) -> np.ndarray:
    n = b.cfg["close_frames"]
    a = np.ones(num_frames)
    for it in b.interactions:
        for k in range(1, n + 1):
            if 0 <= it.contact - k < num_frames:
                a[it.contact - k] = min(a[it.contact - k], (k / n) ** 0.75)
            if 0 <= it.separation - 1 + k < num_frames:
                a[it.separation - 1 + k] = min(a[it.separation - 1 + k], (k / n) ** 0.75)
        a[it.contact : it.separation] = 0.0
    return a


def _object_poses(objects, b: _Builder, hand_pose, num_frames: int) -> np.ndarray:
    """Rest poses, then rigid attachment to the hand over each [contact, separation)."""
    poses = np.zeros((len(objects), num_frames, 4, 4))
    current = {}
    for o in objects:
        current[o.id] = b.initial_poses.get(o.id, o.pose).copy()
        poses[o.id, :] = current[o.id]
    for it in sorted(b.interactions, key=lambda i: i.contact):
        k = it.object_id
        kind = objects[k].kind
        rel = np.linalg.inv(hand_pose[it.contact]) @ current[k]
        for t in range(it.contact, it.separation):
            if kind == "drawer":
                # The rail is the drawer's only freedom: it takes the hand's motion along it.
                rail = np.asarray(objects[k].extra["rail"])
                moved = (hand_pose[t, :3, 3] - hand_pose[it.contact, :3, 3]) @ rail
                poses[k, t] = current[k]
                poses[k, t, :3, 3] = current[k][:3, 3] + moved * rail
            else:
                poses[k, t] = hand_pose[t] @ rel
        final = poses[k, it.separation - 1].copy()
        if kind in ("box", "cylinder", "bottle"):
            final[2, 3] = 0.0  # set down: a release a frame early lets it settle the last mm
        poses[k, it.separation :] = final
        current[k] = final
    return poses


def _add_distractors(plan: Plan, rng, clutter, used_colours, keep_out, new_object, targets):
    """Clutter: look-alikes near the target and objects the hand passes in front of in 2D."""
    n_similar = {"low": 0, "mid": 1, "high": 2}[clutter]
    n_behind = {"low": 0, "mid": 1, "high": 2}[clutter]
    n_other = {
        "low": int(rng.integers(1, 3)),
        "mid": int(rng.integers(1, 3)),
        "high": int(rng.integers(2, 4)),
    }[clutter]
    free_targets = [t for t in targets if t.kind in ("box", "cylinder", "bottle")]
    hand_pts = _hand_sweep(plan)
    sight = _hand_sight(plan)

    def fits(o: ObjectSpec) -> bool:
        others = plan.objects[: plan.object_poses.shape[0]]
        height = o.size.get("h", 0.1) + o.size.get("neck", 0.0) + 0.03
        tracks = plan.object_poses[:, :, :2, 3]  # [K, T, 2]
        near = np.linalg.norm(tracks - o.pose[:2, 3], axis=2)  # [K, T]
        # a carried object may pass over it: only a track that is low there collides
        low = plan.object_poses[:, :, 2, 3] < height
        for q in others:
            if np.any((near[q.id] < o.footprint + q.footprint + 0.02) & low[q.id]):
                return False
        if any(np.linalg.norm(o.pose[:2, 3] - k[:2]) < o.footprint + k[2] for k in keep_out):
            return False
        d = np.linalg.norm(hand_pts[:, :2] - o.pose[:2, 3], axis=1)
        if np.any((d < o.footprint + 0.025) & (hand_pts[:, 2] < height)):
            return False
        # Only a behind-the-path distractor may meet the hand in the image: elsewhere a hand
        # passing in front of an object would look like contact without being labelled so.
        return o.behind_path or not _meets_in_image(sight, o, height)

    def commit(o: ObjectSpec) -> None:
        poses = np.broadcast_to(o.pose, (1, plan.num_frames, 4, 4))
        plan.object_poses = np.concatenate([plan.object_poses, poses], axis=0)

    def attempt(kind, colour, where, tries=25, **flags) -> None:
        o = new_object(kind, colour)
        for _ in range(tries):
            xy = where()
            if xy is None:
                continue
            _place(o, xy, rng.uniform(-0.6, 0.6))
            for k, v in flags.items():
                setattr(o, k, v)
            if fits(o):
                commit(o)
                return
        plan.objects.pop()
        used_colours.pop()

    for _ in range(n_similar if free_targets else 0):
        tgt = free_targets[int(rng.integers(len(free_targets)))]
        colour = tgt.colour if rng.random() < 0.5 else None
        start = plan.object_poses[tgt.id, 0, :2, 3]
        attempt(
            tgt.kind,
            colour,
            lambda p=start: p + _ring(rng, 0.08, 0.15),
            similar_to_target=True,
        )
    for _ in range(n_behind):
        kind = str(rng.choice(["box", "cylinder", "bottle"]))
        attempt(kind, None, lambda: _behind_spot(plan, rng), tries=80, behind_path=True)
    for _ in range(n_other):
        kind = str(rng.choice(["box", "cylinder", "bottle"]))
        attempt(kind, None, lambda: _anywhere(rng))


def _ring(rng, lo, hi) -> np.ndarray:
    a = rng.uniform(0, 2 * math.pi)
    return rng.uniform(lo, hi) * np.array([math.cos(a), math.sin(a)])


def _hand_sweep(plan: Plan) -> np.ndarray:
    """World points the hand occupies over the clip (wrist, palm, fingertips): for clearances."""
    from egoloc_jax.synth.hand import tip_targets

    rot, pos = plan.hand_pose[:, :3, :3], plan.hand_pose[:, :3, 3]
    pts = [pos, np.einsum("tij,j->ti", rot, np.array([0.0, 0.05, 0.0])) + pos]
    s = plan.hand_scale
    local = {name: [] for name in ("thumb", "index", "middle", "ring", "little")}
    for t in range(plan.num_frames):
        tips = tip_targets(plan.aperture[t], plan.grip[t], s, plan.grasp_depth[t])
        for name in local:
            local[name].append(tips[name])
    for tips in local.values():
        pts.append(np.einsum("tij,tj->ti", rot, np.array(tips)) + pos)
    return np.concatenate(pts)


# Angular margin (radians, about 5 px of a 424 px wide frame) by which a distractor must clear the
# hand and forearm in the image.
_SIGHT_MARGIN = 0.015


def _hand_sight(plan: Plan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per frame: the eye [T, 3], points of the hand and forearm [T, P, 3] and their radii [P]."""
    from egoloc_jax.synth.hand import tip_targets

    s = plan.hand_scale
    rot, pos = plan.hand_pose[:, :3, :3], plan.hand_pose[:, :3, 3]
    pts = [pos, np.einsum("tij,j->ti", rot, np.array([0.0, 0.05, 0.0]) * s) + pos]
    radii = [0.03 * s, 0.05 * s]
    for f in (0.25, 0.5, 0.75, 1.0):
        pts.append(pos + f * (plan.elbow - pos))
        radii.append(0.024 * s)
    names = ("thumb", "index", "middle", "ring", "little")
    tips = np.zeros((plan.num_frames, len(names), 3))
    for t in range(plan.num_frames):
        local = tip_targets(plan.aperture[t], plan.grip[t], s, plan.grasp_depth[t])
        tips[t] = [local[n] for n in names]
    for j in range(len(names)):
        pts.append(np.einsum("tij,tj->ti", rot, tips[:, j]) + pos)
        radii.append(0.014 * s)
    return plan.cam_to_world[:, :3, 3], np.stack(pts, axis=1), np.array(radii)


def _meets_in_image(sight, o: ObjectSpec, height: float) -> bool:
    """Whether the hand or forearm comes near the object in the image in any frame."""
    eye, pts, radii = sight
    centre = o.pose[:3, 3]
    obj = np.array([centre + np.array([0.0, 0.0, z]) for z in np.linspace(0.0, height - 0.03, 4)])
    to_obj = obj[None] - eye[:, None]  # [T, Q, 3]
    to_hand = pts - eye[:, None]  # [T, P, 3]
    d_obj = np.linalg.norm(to_obj, axis=2)
    d_hand = np.linalg.norm(to_hand, axis=2)
    cos = np.einsum("tqc,tpc->tqp", to_obj, to_hand) / (d_obj[:, :, None] * d_hand[:, None, :])
    angle = np.arccos(np.clip(cos, -1.0, 1.0))
    reach = o.footprint / d_obj[:, :, None] + radii / d_hand[:, None, :] + _SIGHT_MARGIN
    return bool(np.any(angle < reach))


def _behind_spot(plan: Plan, rng) -> np.ndarray | None:
    """A desk spot on the camera ray through the moving hand, behind it: 2D overlap, no touch."""
    t = int(rng.integers(1, plan.num_frames))
    hand = plan.hand_pose[t][:3, 3] + plan.hand_pose[t][:3, :3] @ np.array([0, 0.05, -0.02])
    eye = plan.cam_to_world[t][:3, 3]
    ray = hand - eye
    z_hit = rng.uniform(0.015, 0.04)  # where the ray meets the object: low, so well behind
    if ray[2] >= -1e-3:
        return None
    lam = (z_hit - eye[2]) / ray[2]
    if lam <= 1.05:
        return None
    return (eye + lam * ray)[:2]


def _anywhere(rng) -> np.ndarray:
    (x0, x1), (y0, y1) = DESK_REGION
    return np.array([rng.uniform(x0 - 0.1, x1 + 0.1), rng.uniform(y0, y1 + 0.1)])


def _camera(b: _Builder, times: np.ndarray, rng, *, aside: bool) -> np.ndarray:
    """Head motion: look-at following the work with lag, slow sway, small jitter."""
    focus = b.focus(times)
    look = LOOK + 0.35 * (focus - LOOK)
    n = len(times)
    amp = rng.uniform(0.6, 1.0, 3)
    sway = np.zeros((n, 3))
    for axis in range(3):
        for _ in range(2):
            f = rng.uniform(0.08, 0.3)
            sway[:, axis] += (
                amp[axis] * 0.012 * np.sin(2 * math.pi * f * times + rng.uniform(0, 6.3))
            )
    eye = EYE + sway + rng.uniform(-0.015, 0.015, 3)
    look = look + sway * np.array([2.0, 1.0, 1.5])
    roll = np.zeros(n)
    for _ in range(2):
        roll += math.radians(1.5) * np.sin(
            2 * math.pi * rng.uniform(0.05, 0.2) * times + rng.uniform(0, 6.3)
        )
    poses = np.zeros((n, 4, 4))
    side = (1 if rng.random() < 0.5 else -1) * rng.uniform(0.27, 0.33)
    for t in range(n):
        target = look[t]
        if aside:
            target = target + np.array([side, 0.0, 0.0])
        poses[t] = look_at(eye[t], target, roll[t])
    # jitter: tiny per-frame rotation and translation noise, as of a head-mounted camera
    jit_r = rng.normal(0, math.radians(0.05), (n, 3))
    jit_t = rng.normal(0, 0.0004, (n, 3))
    for t in range(n):
        r = rot_axis(np.array([1.0, 0, 0]), jit_r[t, 0]) @ rot_axis(
            np.array([0, 1.0, 0]), jit_r[t, 1]
        )
        poses[t, :3, :3] = poses[t, :3, :3] @ r @ rot_z(jit_r[t, 2])
        poses[t, :3, 3] += jit_t[t]
    return poses
