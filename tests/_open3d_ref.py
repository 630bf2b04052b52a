"""Open3D point-to-plane registration of depth frames: the reference the egomotion tests and the
ICP benchmark compare against. Both return T_rel mapping frame t's camera into frame t-1's, the
convention of `egoloc_jax.kernels.icp`.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from egoloc_jax._optional import import_open3d


def open3d() -> ModuleType:
    o3d = import_open3d()
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    return o3d


def depth_to_points(depth: np.ndarray, intrinsics: np.ndarray, stride: int) -> np.ndarray:
    """Camera-frame points [N, 3] of every `stride`-th pixel with a reading."""
    fx, fy, cx, cy = intrinsics
    off = stride // 2
    z = depth[off::stride, off::stride].astype(np.float64)
    v, u = np.mgrid[off : depth.shape[0] : stride, off : depth.shape[1] : stride]
    ok = z > 0
    return np.stack([(u[ok] - cx) / fx * z[ok], (v[ok] - cy) / fy * z[ok], z[ok]], axis=1)


class LegacyIcp:
    """o3d.pipelines.registration point-to-plane ICP on pixel-grid-subsampled clouds.

    Normals by KD-tree (hybrid radius search), as a user of the legacy API would write it.
    """

    def __init__(
        self,
        intrinsics: np.ndarray,
        stride: int = 4,
        max_corr_m: float = 0.05,
        iterations: int = 30,
        normal_radius_m: float = 0.05,
    ) -> None:
        self.o3d = open3d()
        self.intrinsics = np.asarray(intrinsics, np.float64)
        self.stride = stride
        self.max_corr = max_corr_m
        self.iterations = iterations
        self.radius = normal_radius_m

    def cloud(self, depth: np.ndarray) -> Any:
        reg = self.o3d
        pcd = reg.geometry.PointCloud(
            reg.utility.Vector3dVector(depth_to_points(depth, self.intrinsics, self.stride))
        )
        pcd.estimate_normals(reg.geometry.KDTreeSearchParamHybrid(radius=self.radius, max_nn=30))
        pcd.orient_normals_towards_camera_location(np.zeros(3))
        return pcd

    def register(self, source: Any, target: Any, init: np.ndarray | None = None) -> np.ndarray:
        reg = self.o3d.pipelines.registration
        result = reg.registration_icp(
            source,
            target,
            self.max_corr,
            np.eye(4) if init is None else init,
            reg.TransformationEstimationPointToPlane(),
            reg.ICPConvergenceCriteria(max_iteration=self.iterations),
        )
        return np.asarray(result.transformation)

    def pair(self, source_depth: np.ndarray, target_depth: np.ndarray) -> np.ndarray:
        return self.register(self.cloud(source_depth), self.cloud(target_depth))


class TensorOdometry:
    """o3d.t.pipelines.odometry multi-scale RGB-D odometry, point-to-plane method."""

    def __init__(self, intrinsics: np.ndarray, depth_max_m: float = 4.0) -> None:
        self.o3d = open3d()
        fx, fy, cx, cy = np.asarray(intrinsics, np.float64)
        self.k = self.o3d.core.Tensor(
            np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], np.float64), self.o3d.core.float64
        )
        self.depth_max = depth_max_m
        odo = self.o3d.t.pipelines.odometry
        self.criteria = [
            odo.OdometryConvergenceCriteria(10),
            odo.OdometryConvergenceCriteria(5),
            odo.OdometryConvergenceCriteria(3),
        ]

    def image(self, depth: np.ndarray) -> Any:
        t = self.o3d.t.geometry
        d = t.Image(self.o3d.core.Tensor(np.ascontiguousarray(depth, np.float32)))
        # The point-to-plane method reads only depth; a colour image must still be present.
        c = t.Image(self.o3d.core.Tensor(np.zeros((*depth.shape, 3), np.float32)))
        return t.RGBDImage(c, d)

    def register(self, source: Any, target: Any, init: np.ndarray | None = None) -> np.ndarray:
        odo = self.o3d.t.pipelines.odometry
        init_t = self.o3d.core.Tensor(np.eye(4) if init is None else init, self.o3d.core.float64)
        result = odo.rgbd_odometry_multi_scale(
            source,
            target,
            self.k,
            init_t,
            1.0,
            self.depth_max,
            self.criteria,
            odo.Method.PointToPlane,
        )
        return result.transformation.numpy()

    def pair(self, source_depth: np.ndarray, target_depth: np.ndarray) -> np.ndarray:
        return self.register(self.image(source_depth), self.image(target_depth))


def chain(rel: np.ndarray) -> np.ndarray:
    """poses [T, 4, 4] (frame t -> frame 0) from relative poses rel[t-1] = T(t -> t-1)."""
    poses = [np.eye(4)]
    for r in rel:
        poses.append(poses[-1] @ r)
    return np.stack(poses)
