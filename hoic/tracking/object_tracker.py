"""6-DoF object tracking: ICP of each frame's object points to the object model, while the model is
fused by TSDF in the object frame (Sec. 4.1, kinematic estimator; SingleDepth reconstructs the
object while it tracks it).

The object frame of a capture ("local" frame) is set at the first frame where the object is seen:
origin at the centroid of its visible points, axes = world axes (z up, against gravity). The object
stage later moves every capture's local frame onto the object's one canonical frame.

Per frame: predict the pose with a constant-velocity model, ICP (open3d, point-to-plane, Tukey
kernel) of the observed object points (camera frame) to the model points (object frame), then fuse
the frame into the TSDF when the fit is good. The ICP model is the TSDF's zero crossing, refreshed
every few frames (frame-to-model tracking, not frame-to-frame: drift does not accumulate while the
model covers the visible side).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from hoic import geometry
from hoic.tracking.reconstruction import ObjectVolume


@dataclass
class ObjectFit:
    world_from_object: np.ndarray  # (4, 4)
    fitness: float  # share of observed points with a model point within icp_max_dist_m
    rmse: float  # m, of those inliers
    num_points: int
    lost: bool


class ObjectTracker:
    """Stateful frame-to-model object tracker with TSDF fusion. Keyword arguments = the
    ``tracking.object`` config section."""

    def __init__(
        self,
        K: np.ndarray,
        width: int,
        height: int,
        world_from_camera: np.ndarray,
        *,
        voxel_m: float = 0.002,
        sdf_trunc_m: float = 0.005,
        num_points: int = 500,
        icp_max_dist_m: float = 0.01,
        icp_iterations: int = 10,
        tukey_m: float = 0.005,
        model_refresh: int = 3,
        model_voxel_m: float = 0.004,
        min_points: int = 40,
        min_fitness: float = 0.3,
        max_rmse_m: float = 0.005,
        seed: int = 0,
    ):
        self.K = np.asarray(K, float)
        self.world_from_camera = np.asarray(world_from_camera, float)
        self.camera_from_world = np.linalg.inv(self.world_from_camera)
        self.volume = ObjectVolume(K, width, height, voxel_m=voxel_m, sdf_trunc_m=sdf_trunc_m)
        self.num_points = num_points
        self.max_dist = icp_max_dist_m
        self.criteria = o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=icp_iterations)
        self.estimation = o3d.pipelines.registration.TransformationEstimationPointToPlane(
            o3d.pipelines.registration.TukeyLoss(k=tukey_m)
        )
        self.model_refresh = model_refresh
        self.model_voxel = model_voxel_m
        self.min_points, self.min_fitness, self.max_rmse = min_points, min_fitness, max_rmse_m
        self.rng = np.random.default_rng(seed)
        self.world_from_object: np.ndarray | None = None
        self._prev: np.ndarray | None = None
        self.model: o3d.geometry.PointCloud | None = None
        self._model_pts = np.zeros((0, 3))
        self._since_refresh = 0

    @property
    def started(self) -> bool:
        return self.world_from_object is not None

    def _points(self, depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
        v, u = np.nonzero(mask & (depth > 0))
        if len(v) > self.num_points:
            pick = self.rng.choice(len(v), self.num_points, replace=False)
            v, u = v[pick], u[pick]
        z = depth[v, u].astype(float)
        return np.stack([(u - self.K[0, 2]) / self.K[0, 0] * z, (v - self.K[1, 2]) / self.K[1, 1] * z, z], 1)

    def _refresh_model(self) -> None:
        pc = self.volume.point_cloud()
        if len(pc.points) < self.min_points:
            return
        pc = pc.voxel_down_sample(self.model_voxel)
        if not pc.has_normals():
            pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * self.model_voxel, max_nn=20))
        self.model = pc
        self._model_pts = np.asarray(pc.points)
        self._since_refresh = 0

    def step(self, depth: np.ndarray, mask: np.ndarray) -> ObjectFit:
        """Track one frame: depth (H, W) m and the object mask (H, W) at processing resolution."""
        pts = self._points(depth, mask)
        n = len(pts)
        masked = np.where(mask, depth, 0.0).astype(np.float32)
        if not self.started:
            if n < self.min_points:
                return ObjectFit(np.eye(4), 0.0, np.inf, n, True)
            T = np.eye(4)
            T[:3, 3] = geometry.transform_points(self.world_from_camera, pts).mean(axis=0)
            self.world_from_object = T
            self.volume.integrate(masked, self.camera_from_world @ T)
            self._refresh_model()
            return ObjectFit(T.copy(), 1.0, 0.0, n, False)
        # constant-velocity prediction in the world frame
        pred = self.world_from_object
        if self._prev is not None:
            pred = self.world_from_object @ np.linalg.inv(self._prev) @ self.world_from_object
            pred = _orthonormalise(pred)
        if n < self.min_points or self.model is None:
            return ObjectFit(self.world_from_object.copy(), 0.0, np.inf, n, True)
        src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        object_from_camera0 = np.linalg.inv(pred) @ self.world_from_camera
        res = o3d.pipelines.registration.registration_icp(
            src, self.model, self.max_dist, object_from_camera0, self.estimation, self.criteria
        )
        ok = res.fitness >= self.min_fitness and res.inlier_rmse <= self.max_rmse
        if not ok:
            return ObjectFit(self.world_from_object.copy(), res.fitness, res.inlier_rmse, n, True)
        T = self.world_from_camera @ np.linalg.inv(np.asarray(res.transformation))
        self._prev, self.world_from_object = self.world_from_object, T
        self.volume.integrate(masked, self.camera_from_world @ T)
        self._since_refresh += 1
        if self._since_refresh >= self.model_refresh:
            self._refresh_model()
        return ObjectFit(T.copy(), res.fitness, res.inlier_rmse, n, False)

    def model_points_world(self, max_points: int = 400) -> np.ndarray:
        """Model surface points in world at the current pose (for hand-object non-penetration)."""
        if self.world_from_object is None or len(self._model_pts) == 0:
            return np.zeros((0, 3))
        p = self._model_pts
        if len(p) > max_points:
            p = p[:: int(np.ceil(len(p) / max_points))]
        return geometry.transform_points(self.world_from_object, p)


def _orthonormalise(T: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(T[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    out = T.copy()
    out[:3, :3] = R
    return out
