"""A vectorised NumPy ray caster of analytic primitives with a z-buffer.

Rays leave the camera centre through pixel centres as d = ((u - cx)/fx, (v - cy)/fy, 1), so the ray
parameter t of a hit is its camera z: the depth image needs no conversion. Each primitive is tested only
inside the screen rectangle of its bounding points, so a finger costs a few hundred pixels, not the frame.
All per-pixel arithmetic is float32; scalars are Python floats so NumPy keeps float32.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoloc_jax.io.types import Intrinsics

__all__ = ["Box", "Capsule", "Cylinder", "Frame", "Renderer", "Room", "Sphere"]

NEAR = 0.03  # metres; anything nearer is clipped, like a camera's minimum focus


@dataclass(frozen=True)
class Sphere:
    material: int
    centre: np.ndarray
    radius: float


@dataclass(frozen=True)
class Capsule:
    material: int
    a: np.ndarray
    b: np.ndarray
    radius: float


@dataclass(frozen=True)
class Box:
    """An oriented box: `pose` maps box coordinates (centred) to world; `half` are half-extents."""

    material: int
    pose: np.ndarray
    half: np.ndarray


@dataclass(frozen=True)
class Cylinder:
    """A capped cylinder along the local z axis of `pose` (centred), radius and half-height."""

    material: int
    pose: np.ndarray
    radius: float
    half_height: float


@dataclass(frozen=True)
class Room:
    """An axis-aligned box seen from inside; one material per face: -x, +x, -y, +y, -z, +z."""

    materials: tuple[int, int, int, int, int, int]
    lo: np.ndarray
    hi: np.ndarray


@dataclass
class Frame:
    """Render buffers: camera depth z (inf = nothing), material index, Lambertian shading factor.

    The shading factor is ambient + (1 - ambient) max(0, n . light), computed per primitive on its
    own rectangle: cheaper than keeping three normal planes for a full-frame pass.
    """

    z: np.ndarray
    material: np.ndarray
    shade: np.ndarray


_CORNER_SIGNS = np.array(
    [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float
)
# Corner indices (into _CORNER_SIGNS) of the faces -x, -y, -z, +x, +y, +z, in polygon order.
_FACE_CORNERS = np.array(
    [[0, 1, 3, 2], [0, 1, 5, 4], [0, 2, 6, 4], [4, 5, 7, 6], [2, 3, 7, 6], [1, 3, 7, 5]]
)


def _corners(half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return signs * half


class Renderer:
    """Casts the rays of one camera (`intrinsics`, `width` x `height`) against primitive lists."""

    def __init__(
        self,
        intrinsics: Intrinsics,
        width: int,
        height: int,
        *,
        light_world: np.ndarray | None = None,
        ambient: float = 0.42,
    ) -> None:
        self.k = intrinsics
        self.light_world = (
            np.array([0.0, 0.0, 1.0]) if light_world is None else np.asarray(light_world, float)
        )
        self.ambient = float(ambient)
        self._light = (0.0, 0.0, 1.0)
        self._fxy = np.array([intrinsics.fx, intrinsics.fy])
        self._cxy = np.array([intrinsics.cx, intrinsics.cy])
        self.width = width
        self.height = height
        self.dx = ((np.arange(width) - intrinsics.cx) / intrinsics.fx).astype(np.float32)
        self.dy = ((np.arange(height) - intrinsics.cy) / intrinsics.fy).astype(np.float32)
        self.dd = (self.dx[None, :] ** 2 + self.dy[:, None] ** 2 + 1.0).astype(np.float32)

    # -- screen rectangles -------------------------------------------------------------------
    def _rect(self, pts_cam: np.ndarray) -> tuple[int, int, int, int] | None:
        z = pts_cam[:, 2]
        if z.max() < NEAR:
            return None
        if z.min() < NEAR:
            return 0, self.height, 0, self.width
        u = self.k.fx * pts_cam[:, 0] / z + self.k.cx
        v = self.k.fy * pts_cam[:, 1] / z + self.k.cy
        u0 = max(int(np.floor(u.min())) - 1, 0)
        u1 = min(int(np.ceil(u.max())) + 2, self.width)
        v0 = max(int(np.floor(v.min())) - 1, 0)
        v1 = min(int(np.ceil(v.max())) + 2, self.height)
        if u0 >= u1 or v0 >= v1:
            return None
        return v0, v1, u0, u1

    def _rays(self, rect: tuple[int, int, int, int]):
        v0, v1, u0, u1 = rect
        return self.dx[None, u0:u1], self.dy[v0:v1, None], self.dd[v0:v1, u0:u1]

    # -- main entry --------------------------------------------------------------------------
    def render(self, prims: list, world_to_cam: np.ndarray) -> Frame:
        h, w = self.height, self.width
        frame = Frame(
            z=np.full((h, w), np.inf, np.float32),
            material=np.zeros((h, w), np.uint8),
            shade=np.full((h, w), self.ambient, np.float32),
        )
        rot = world_to_cam[:3, :3]
        light = rot @ self.light_world
        self._light = (float(light[0]), float(light[1]), float(light[2]))
        trans = world_to_cam[:3, 3]
        for prim in prims:
            if isinstance(prim, Capsule):
                a = rot @ prim.a + trans
                b = rot @ prim.b + trans
                self._capsule(frame, prim.material, a, b, prim.radius)
            elif isinstance(prim, Sphere):
                self._sphere(frame, prim.material, rot @ prim.centre + trans, prim.radius)
            elif isinstance(prim, Box):
                pose = world_to_cam @ prim.pose
                self._box(frame, prim.material, pose, prim.half)
            elif isinstance(prim, Cylinder):
                pose = world_to_cam @ prim.pose
                self._cylinder(frame, prim.material, pose, prim.radius, prim.half_height)
            elif isinstance(prim, Room):
                self._room(frame, prim, world_to_cam)
            else:
                raise TypeError(f"unknown primitive {type(prim).__name__}")
        return frame

    # -- z-buffer write ----------------------------------------------------------------------
    def _lambert(self, nx, ny, nz):
        lx, ly, lz = self._light
        a = self.ambient
        if np.isscalar(nx):
            return a + (1.0 - a) * max(nx * lx + ny * ly + nz * lz, 0.0)
        lam = nx * lx + ny * ly + nz * lz
        np.maximum(lam, 0.0, out=lam)
        return lam * (1.0 - a) + a

    def _write(self, frame: Frame, rect, material: int, hit, t, nx, ny, nz) -> None:
        v0, v1, u0, u1 = rect
        zr = frame.z[v0:v1, u0:u1]
        win = hit & (t < zr)
        if not win.any():
            return
        np.copyto(zr, t, where=win)
        np.copyto(frame.material[v0:v1, u0:u1], np.uint8(material), where=win)
        np.copyto(frame.shade[v0:v1, u0:u1], self._lambert(nx, ny, nz), where=win)

    # -- primitives --------------------------------------------------------------------------
    def _sphere(self, frame: Frame, material: int, c: np.ndarray, r: float) -> None:
        rect = self._rect(c[None, :] + _corners(np.full(3, r)))
        if rect is None:
            return
        dx, dy, dd = self._rays(rect)
        c0, c1, c2 = (float(x) for x in c)
        r = float(r)
        b = dx * c0 + dy * c1 + c2
        disc = b * b - dd * (c0 * c0 + c1 * c1 + c2 * c2 - r * r)
        hit = disc > 0
        t = (b - np.sqrt(np.maximum(disc, 0.0))) / dd
        hit &= t > NEAR
        inv = 1.0 / r
        self._write(
            frame, rect, material, hit, t, (t * dx - c0) * inv, (t * dy - c1) * inv, (t - c2) * inv
        )

    def _capsule(self, frame: Frame, material: int, a: np.ndarray, b: np.ndarray, r: float) -> None:
        half = np.full(3, r)
        rect = self._rect(np.concatenate([a + _corners(half), b + _corners(half)]))
        if rect is None:
            return
        dx, dy, dd = self._rays(rect)
        r = float(r)
        a0, a1, a2 = (float(x) for x in a)
        b0, b1, b2 = (float(x) for x in b)
        ba0, ba1, ba2 = b0 - a0, b1 - a1, b2 - a2
        oa0, oa1, oa2 = -a0, -a1, -a2
        baba = ba0 * ba0 + ba1 * ba1 + ba2 * ba2
        baoa = ba0 * oa0 + ba1 * oa1 + ba2 * oa2
        oaoa = oa0 * oa0 + oa1 * oa1 + oa2 * oa2
        bard = dx * ba0 + dy * ba1 + ba2
        rdoa = dx * oa0 + dy * oa1 + oa2
        qa = baba * dd - bard * bard
        qb = baba * rdoa - baoa * bard
        qc = baba * oaoa - baoa * baoa - r * r * baba
        h = qb * qb - qa * qc
        hit = h >= 0
        t = (-qb - np.sqrt(np.maximum(h, 0.0))) / np.where(qa > 1e-12, qa, 1e-12)
        y = baoa + t * bard
        body = (y > 0) & (y < baba)
        # Off the body: the ray meets the end sphere on the side it overshot (Quilez's capsule).
        low = y <= 0
        oc0 = np.where(low, oa0, -b0)
        oc1 = np.where(low, oa1, -b1)
        oc2 = np.where(low, oa2, -b2)
        sb = dx * oc0 + dy * oc1 + oc2
        sc = oc0 * oc0 + oc1 * oc1 + oc2 * oc2 - r * r
        sh = sb * sb - dd * sc
        tcap = (-sb - np.sqrt(np.maximum(sh, 0.0))) / dd
        t = np.where(body, t, tcap)
        hit &= body | (sh > 0)
        hit &= t > NEAR
        px, py, pz = t * dx, t * dy, t
        s = np.clip(((px - a0) * ba0 + (py - a1) * ba1 + (pz - a2) * ba2) / baba, 0.0, 1.0)
        inv = 1.0 / r
        self._write(
            frame,
            rect,
            material,
            hit,
            t,
            (px - a0 - s * ba0) * inv,
            (py - a1 - s * ba1) * inv,
            (pz - a2 - s * ba2) * inv,
        )

    @staticmethod
    def _local(dx, dy, rot: np.ndarray):
        """Ray directions in a primitive's frame: d_local = R^T d, as three planes."""
        r = [[float(x) for x in row] for row in rot]
        return (
            dx * r[0][0] + dy * r[1][0] + r[2][0],
            dx * r[0][1] + dy * r[1][1] + r[2][1],
            dx * r[0][2] + dy * r[1][2] + r[2][2],
        )

    @staticmethod
    def _safe_inv(d):
        return 1.0 / np.where(np.abs(d) > 1e-9, d, 1e-9)

    def _box(self, frame: Frame, material: int, pose: np.ndarray, half: np.ndarray) -> None:
        """Boxes are planar: rasterise each front face with OpenCV and solve its plane per pixel.

        For a plane n.p = k, 1/z = (n_x dx + n_y dy + n_z) / k is a sum of a row and a column
        vector, so a face costs a handful of operations on its rectangle instead of a slab test.
        """
        import cv2

        rot, c = pose[:3, :3], pose[:3, 3]
        corners = _CORNER_SIGNS * half @ rot.T + c  # [8, 3] camera coordinates
        normals = np.concatenate([-rot.T, rot.T])  # faces -x, -y, -z, +x, +y, +z
        ks = np.einsum("fi,fi->f", normals, corners[_FACE_CORNERS[:, 0]])
        z = corners[:, 2]
        all_front = bool(z.min() >= NEAR)
        if all_front:
            uv = corners[:, :2] / z[:, None] * self._fxy + self._cxy
        for f in np.nonzero(ks < -1e-9)[0]:  # front faces only: the camera sits at the origin
            idx = _FACE_CORNERS[f]
            if all_front:
                puv = uv[idx]
            else:
                poly = _clip_near(corners[idx])
                if poly is None:
                    continue
                puv = poly[:, :2] / poly[:, 2:3] * self._fxy + self._cxy
            lo = np.floor(puv.min(axis=0)).astype(int)
            hi = np.ceil(puv.max(axis=0)).astype(int) + 1
            u0, v0 = max(lo[0], 0), max(lo[1], 0)
            u1, v1 = min(hi[0], self.width), min(hi[1], self.height)
            if u0 >= u1 or v0 >= v1:
                continue
            mask = np.zeros((v1 - v0, u1 - u0), np.uint8)
            pts = np.round((puv - (u0, v0)) * 16.0).astype(np.int32)
            cv2.fillConvexPoly(mask, pts, 1, lineType=cv2.LINE_8, shift=4)
            rect = (v0, v1, u0, u1)
            n = normals[f]
            inv_k = 1.0 / float(ks[f])
            invz = self.dx[None, u0:u1] * float(n[0] * inv_k) + (
                self.dy[v0:v1, None] * float(n[1] * inv_k) + float(n[2] * inv_k)
            )
            hit = (mask > 0) & (invz > 1e-3)
            t = 1.0 / np.maximum(invz, 1e-3)
            self._write(frame, rect, material, hit, t, float(n[0]), float(n[1]), float(n[2]))

    def _cylinder(self, frame: Frame, material: int, pose: np.ndarray, r: float, hh: float) -> None:
        rot, c = pose[:3, :3], pose[:3, 3]
        rect = self._rect(_corners(np.array([r, r, hh])) @ rot.T + c)
        if rect is None:
            return
        dx, dy, _ = self._rays(rect)
        o0, o1, o2 = (float(x) for x in -(rot.T @ c))
        d0, d1, d2 = self._local(dx, dy, rot)
        r, hh = float(r), float(hh)
        qa = np.maximum(d0 * d0 + d1 * d1, 1e-12)
        qb = o0 * d0 + o1 * d1
        qc = o0 * o0 + o1 * o1 - r * r
        h = qb * qb - qa * qc
        hit = h >= 0
        sq = np.sqrt(np.maximum(h, 0.0))
        tc1 = (-qb - sq) / qa
        tc2 = (-qb + sq) / qa
        inv = self._safe_inv(d2)
        t1 = (-hh - o2) * inv
        t2 = (hh - o2) * inv
        tz1, tz2 = np.minimum(t1, t2), np.maximum(t1, t2)
        tn = np.maximum(tc1, tz1)
        hit &= (tn <= np.minimum(tc2, tz2)) & (tn > NEAR)
        if not hit.any():
            return
        side = tc1 > tz1
        inv_r = 1.0 / r
        lx = np.where(side, (o0 + tn * d0) * inv_r, 0.0)
        ly = np.where(side, (o1 + tn * d1) * inv_r, 0.0)
        lz = np.where(side, 0.0, -np.sign(d2))
        rr = [[float(x) for x in row] for row in rot]
        self._write(
            frame,
            rect,
            material,
            hit,
            tn,
            lx * rr[0][0] + ly * rr[0][1] + lz * rr[0][2],
            lx * rr[1][0] + ly * rr[1][1] + lz * rr[1][2],
            lx * rr[2][0] + ly * rr[2][1] + lz * rr[2][2],
        )

    def _room(self, frame: Frame, room: Room, world_to_cam: np.ndarray) -> None:
        """The room's six faces seen from inside, each a polygon clipped to the near plane."""
        import cv2

        rot, trans = world_to_cam[:3, :3], world_to_cam[:3, 3]
        lo, hi = np.asarray(room.lo, float), np.asarray(room.hi, float)
        corners = (lo + (hi - lo) * (_CORNER_SIGNS + 1) / 2) @ rot.T + trans
        # Seams between faces can miss a pixel; they read as the wall behind, not as nothing.
        frame.z[...] = 1e4
        frame.material[...] = room.materials[3]
        for f in range(6):
            axis, side = f % 3, (1 if f >= 3 else 0)
            n = rot[:, axis] * (1.0 if side == 0 else -1.0)  # inward normal, camera coordinates
            idx = _FACE_CORNERS[f]
            poly = _clip_near(corners[idx])
            if poly is None:
                continue
            k = float(n @ corners[idx[0]])
            if k >= -1e-9:
                continue
            puv = poly[:, :2] / poly[:, 2:3] * self._fxy + self._cxy
            puv = np.clip(puv, -4 * self.width, 4 * self.width)
            lo_px = np.floor(puv.min(axis=0)).astype(int)
            hi_px = np.ceil(puv.max(axis=0)).astype(int) + 1
            u0, v0 = max(lo_px[0], 0), max(lo_px[1], 0)
            u1, v1 = min(hi_px[0], self.width), min(hi_px[1], self.height)
            if u0 >= u1 or v0 >= v1:
                continue
            mask = np.zeros((v1 - v0, u1 - u0), np.uint8)
            pts = np.round((puv - (u0, v0)) * 16.0).astype(np.int32)
            cv2.fillConvexPoly(mask, pts, 1, lineType=cv2.LINE_8, shift=4)
            inv_k = 1.0 / k
            invz = self.dx[None, u0:u1] * float(n[0] * inv_k) + (
                self.dy[v0:v1, None] * float(n[1] * inv_k) + float(n[2] * inv_k)
            )
            hit = (mask > 0) & (invz > 1e-4)
            t = 1.0 / np.maximum(invz, 1e-4)
            material = room.materials[2 * axis + side]
            self._write(frame, (v0, v1, u0, u1), material, hit, t, *(float(x) for x in n))


def _clip_near(poly: np.ndarray) -> np.ndarray | None:
    """Clip a convex polygon [N, 3] (camera coordinates) to z >= NEAR (Sutherland-Hodgman)."""
    z = poly[:, 2]
    if (z >= NEAR).all():
        return poly
    if (z < NEAR).all():
        return None
    out = []
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        pin, qin = p[2] >= NEAR, q[2] >= NEAR
        if pin:
            out.append(p)
        if pin != qin:
            a = (NEAR - p[2]) / (q[2] - p[2])
            out.append(p + a * (q - p))
    return np.array(out) if len(out) >= 3 else None
