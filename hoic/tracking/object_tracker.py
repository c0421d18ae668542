"""6-DoF object tracking: ICP of each frame's object points to the object model, while the model is
fused by TSDF in the object frame (Sec. 4.1, kinematic estimator; SingleDepth reconstructs the
object while it tracks it).

The object frame of a capture ("local" frame) is set at the first frame where the object is seen:
origin at the centroid of its visible points, axes = world axes (z up, against gravity). The object
stage later moves every capture's local frame onto the object's one canonical frame.

Per frame: predict the pose with a constant-velocity model, ICP (open3d, point-to-plane, Tukey
kernel) of the observed object points (camera frame) to the model points (object frame); a failed
fit is retried with a 3x wider correspondence distance from the prediction and from the last pose.
Only confident fits are fused into the TSDF, so a bad frame does not corrupt the model: ICP's
fitness, and at most ``fuse_free_space`` of the model where the camera sees through it
(``free_space``; a wrong pose that matches the visible side keeps fitness near 1). A fit
that puts the model more than ``max_below_table_m`` into the table (world z = 0) is no fit. The ICP
model is the TSDF's zero crossing, refreshed every few frames (frame-to-model tracking, not
frame-to-frame: drift does not accumulate while the model covers the visible side).

Through occlusion (``hidden_pose``, ``ObjectTracker.carry``): an object the hand hides (a sphere
in a power grasp) stays where it was until the hand moves, then moves with it; such a frame
without an object fit is flagged *hidden*, not lost (an estimate from the hand, never fused into
the model). Re-acquisition (``reacquire_after`` > 0): a lost object in view again far from where it
was last (set down elsewhere while hidden) is also searched for from its observed centroid. Both
are opt-in (config ``tracking``).

A fit that moves the object where the observed points do not ask for it (a patch the hand leaves
in view fixes the pose only partly, and ICP slides along the rest) keeps the last pose, or the last
pose moved with the hand (``explained_pose``, ``still_tol_m``).

Known limit (measured on the synthetic captures): when the hand leaves only one flat face of a box
in view, that plane does not fix the pose along itself; while the object really moves along it, the
kept pose lags, and a slide that does explain the points better is taken. Either is reported as
tracked (an honest artifact of a geometry-only tracker).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from hoic import geometry
from hoic.camera import from_pixels, to_pixels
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
        fuse_fitness: float = 0.8,
        max_below_table_m: float | None = None,
        max_free_space: float = 1.0,
        fuse_free_space: float = 1.0,
        free_space_margin_m: float = 0.01,
        reacquire_after: int = 0,
        degenerate_ratio: float = 0.0,
        still_tol_m: float = 0.0,
        grip_ratio: float = 0.0,
        grip_tol_m: float = 0.03,
        grip_axes: int = 3,
        grip_fuse_deg: float = 180.0,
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
        self.fuse_fitness = fuse_fitness
        self.max_below_table = max_below_table_m  # world z = 0 is the table top; None: no table
        self.max_free_space, self.fuse_free_space = max_free_space, fuse_free_space
        self.free_space_margin = free_space_margin_m
        self._depth: np.ndarray | None = None  # this frame's depth, for the free-space test
        # a re-acquisition from the observed centroid is tried after this many frames without a
        # fit (0: never); after one bad frame the last pose is the better start
        self.reacquire_after = int(reacquire_after)
        self._failures = 0
        # pose directions the fit's points constrain less than this share of the best one keep a
        # held pose instead of the fit (``hold_degenerate``); 0: off
        self.degenerate_ratio = float(degenerate_ratio)
        self.still_tol = float(still_tol_m)
        # rotations the fit constrains less than this share of its best direction follow the palm
        # since the last fit that constrained every rotation (``follow_grip``); 0: off
        self.grip_ratio = float(grip_ratio)
        # a followed fit turned more than this (deg) off the grip is not fused
        self.grip_fuse_deg = float(grip_fuse_deg)
        self.grip_agrees = True
        self.grip_axes = int(grip_axes)  # at most this many weakest rotation axes follow the grip
        self.grip_tol = float(grip_tol_m)  # the grip's model centre this far from the fit's: not held
        self.weak_rotations = 0  # of the last fit (``follow_grip``); -1: not measured
        self.grip_followed = False  # the last fit's weak rotations were taken from the grip
        self.rng = np.random.default_rng(seed)
        self.world_from_object: np.ndarray | None = None
        self._prev: np.ndarray | None = None
        self.model: o3d.geometry.PointCloud | None = None
        self._model_pts = np.zeros((0, 3))
        self._model_tree = None
        self._model_radius = 0.0  # m, largest distance of a model point from the model's centroid
        self._since_refresh = 0

    @property
    def started(self) -> bool:
        return self.world_from_object is not None

    def _points(self, depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
        v, u = np.nonzero(mask & (depth > 0))
        if len(v) > self.num_points:
            pick = self.rng.choice(len(v), self.num_points, replace=False)
            v, u = v[pick], u[pick]
        return from_pixels(u, v, depth[v, u].astype(float), self.K)

    def observe(self, depth: np.ndarray, mask: np.ndarray) -> o3d.geometry.PointCloud:
        """This frame's object points (camera frame, a random subset of ``num_points``) as ICP's
        source; the frame's depth is the free-space test's (``free_space``) from now on."""
        self._depth = depth
        return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(self._points(depth, mask)))

    def fit(self, src: o3d.geometry.PointCloud, start: np.ndarray):
        """(world_from_object, ICP result) of ``src`` to the model from the pose ``start``."""
        res = self._icp(src, start, self.max_dist)
        return self._pose(res), res

    def _refresh_model(self) -> None:
        pc = self.volume.point_cloud()
        if len(pc.points) < self.min_points:
            return
        pc = pc.voxel_down_sample(self.model_voxel)
        if not pc.has_normals():
            pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * self.model_voxel, max_nn=20))
        self.use_model(pc)
        self._since_refresh = 0

    def use_model(self, pc: o3d.geometry.PointCloud) -> None:
        """Take ``pc`` (object frame, with normals) as the model ICP fits to."""
        self.model = pc
        self._model_pts = np.asarray(pc.points)
        self._model_tree = None  # built when first needed (``_rms``)
        centred = self._model_pts - self._model_pts.mean(axis=0)
        self._model_radius = float(np.linalg.norm(centred, axis=1).max())

    def step(
        self,
        depth: np.ndarray,
        mask: np.ndarray,
        hold: np.ndarray | None = None,
        grip: np.ndarray | None = None,
    ) -> ObjectFit:
        """Track one frame: depth (H, W) m and the object mask (H, W) at processing resolution;
        ``hold``: the last pose moved with the palm, when a palm is near (None otherwise): the pose
        the fit keeps along the directions it does not constrain (``hold_degenerate``; None: the
        last pose) and the hand's motion of ``explained_pose``; ``grip``: the pose of the last fit
        that constrained every rotation, moved with the palm since (None: no palm holds the object):
        the rotations the fit does not constrain follow it (``follow_grip``)."""
        self.weak_rotations, self.grip_followed, self.grip_agrees = -1, False, True
        pts = self._points(depth, mask)
        n = len(pts)
        self._depth = depth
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
        pred = self.predict()
        if n < self.min_points or self.model is None:
            self._failures += 1
            return ObjectFit(self.world_from_object.copy(), 0.0, np.inf, n, True)
        src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        res, wide = self._icp(src, pred, self.max_dist), False
        if not self._ok(res):
            # the prediction outside ICP's basin (a fast turn under occlusion): a 3x wider pass from
            # the prediction and from the last pose, then the fine one; the better fit wins
            res, wide = self._wider(src, (pred, self.world_from_object), res, wide)
        if not self._ok(res) and len(self._model_pts) and 0 < self.reacquire_after <= self._failures:
            # in view again far from its last pose (moved while hidden): from its observed centroid
            seen = geometry.transform_points(self.world_from_camera, pts).mean(axis=0)
            shift = seen - geometry.transform_points(self.world_from_object, self._model_pts).mean(axis=0)
            if np.linalg.norm(shift) > self.max_dist:
                start = self.world_from_object.copy()
                start[:3, 3] += shift
                res, wide = self._wider(src, (start,), res, wide)
        if not self._ok(res) and self.max_below_table is not None and self._matches(res):
            # matched, but sunk into the table: slid along a direction the visible side does not fix
            # (a bottle along its axis in the hand) and set down; ICP again from it lifted onto the table
            start = self._pose(res)
            start[2, 3] -= self._lowest(start)
            r = self._icp(src, start, self.max_dist)
            if self._ok(r):
                res, wide = r, True
        if not self._ok(res):
            self._failures += 1
            return ObjectFit(self.world_from_object.copy(), res.fitness, res.inlier_rmse, n, True)
        self._failures = 0
        T = self._pose(res)
        if self.degenerate_ratio > 0.0:
            T = self.hold_degenerate(np.asarray(src.points), res, T, hold)
        if self.grip_ratio > 0.0:
            T = self.follow_grip(np.asarray(src.points), res, T, grip)
        if self.still_tol > 0.0:
            T = self.explained_pose(src, res, T, hold)
        self._prev, self.world_from_object = self.world_from_object, T
        # grow the model only from confident fits: a fit that slid off (ICP fitness stays near 1 on
        # a wrong pose that matches the visible side) fused once corrupts every later fit
        if (res.fitness >= self.fuse_fitness and not wide and self.grip_agrees
                and self.free_space(T) <= self.fuse_free_space):
            self.volume.integrate(masked, self.camera_from_world @ T)
            self._since_refresh += 1
            if self._since_refresh >= self.model_refresh:
                self._refresh_model()
        return ObjectFit(T.copy(), res.fitness, res.inlier_rmse, n, False)

    def explained_pose(self, src, res, fit: np.ndarray, carried: np.ndarray | None) -> np.ndarray:
        """The simplest motion that explains the observed points about as well as the fit: none
        (the last pose), else the hand's (``carried``: the last pose moved with the palm; None when
        no palm is near), else the fit. "About as well": the truncated rms point-to-plane distance of
        the points to the model (``_rms``) within ``still_tol_m`` of the fit's. Only a confident
        fit ``res`` (fitness >= ``fuse_fitness``) is so compared: against one that failed to follow
        a fast turn, the last pose explains the points as badly, and keeping it loses the turn.

        A patch of the object that the hand leaves in view (one end of a bar, a cylinder's side)
        fixes the pose only partly: ICP slides along what it does not fix, by the bias of a few
        edge pixels, and a fit that slid at fitness 1 is fused into the model and misleads every
        later frame. A motion the points do not ask for is not taken."""
        if res.fitness < self.fuse_fitness or not self.model.has_normals():
            return fit
        cost = self._rms(src, fit)
        for pose in (self.world_from_object, carried):
            if pose is not None and self._rms(src, pose) <= cost + self.still_tol:
                return np.asarray(pose, float).copy()
        return fit

    def _rms(self, src, world_from_object: np.ndarray) -> float:
        """Truncated rms point-to-plane distance (m) of the observed points to the model at a pose,
        the residual ICP minimises (``residuals``)."""
        return float(np.sqrt(np.mean(self.residuals(src, world_from_object) ** 2)))

    def residuals(self, src, world_from_object: np.ndarray) -> np.ndarray:
        """Each observed point's distance (m) to the model at a pose: a point with a model point
        within the correspondence distance counts its distance to that point's tangent plane, any
        other point that distance. (Not the point-to-point distance: a slide along a face moves
        each point less than the model's point spacing from its nearest model point, and would
        pass for no motion.)"""
        if self._model_tree is None:
            from scipy.spatial import cKDTree

            self._model_tree = cKDTree(self._model_pts)
        A = np.linalg.inv(world_from_object) @ self.world_from_camera  # camera -> object frame
        p = np.asarray(src.points) @ A[:3, :3].T + A[:3, 3]
        d, j = self._model_tree.query(p, distance_upper_bound=self.max_dist)
        near = np.isfinite(d)
        r = np.full(len(p), self.max_dist)
        n = np.asarray(self.model.normals)[j[near]]
        r[near] = np.abs(np.einsum("ij,ij->i", p[near] - self._model_pts[j[near]], n))
        return r

    def _wider(self, src, starts, res, wide):
        """(res, wide): the best of ``res`` and, from each start pose, a 3x wider ICP pass then the
        fine one (``wide`` True when one of those won)."""
        for start in starts:
            coarse = self._icp(src, start, 3 * self.max_dist)
            r = self._icp(src, self._pose(coarse), self.max_dist)
            if (r.fitness, -r.inlier_rmse) > (res.fitness, -res.inlier_rmse):
                res, wide = r, True
        return res, wide

    def hold_degenerate(
        self, pts: np.ndarray, res, world_from_object: np.ndarray, hold: np.ndarray | None = None
    ) -> np.ndarray:
        """The fitted pose with its change since the last pose removed along the directions the
        fit does not constrain (Zhang and Singh's degeneracy-aware solution remapping, 2016).

        Point-to-plane ICP's Gauss-Newton matrix H = sum J^T J, J = [p x n, n] per inlier (model
        frame, a twist of the object about its frame origin, rotations scaled by the model's
        radius), has near-zero eigenvalues along motions the visible surface does not see: a
        cylinder's side sliding along or turning about its axis, a single box face sliding in its
        plane. ICP moves freely along those (a lying cylinder whose end the hand covers slid 76 mm
        at fitness 1), so there the pose keeps ``hold`` (world_from_object; None: the last pose);
        eigen-directions whose eigenvalue is at least ``degenerate_ratio`` times the largest keep
        the fit."""
        J = self._fit_jacobian(pts, res)
        if J is None:
            return world_from_object
        w, V = np.linalg.eigh(J.T @ J)
        good = V[:, w >= self.degenerate_ratio * w.max()]
        if good.shape[1] == 6:
            return world_from_object
        # the change from the last pose in the model frame: object_from_world_last . world_from_fit
        # (not the constant-velocity prediction: a motion kept there never decays, and a box
        # tracked so ran away from a camera that saw one face at a time)
        base = self.world_from_object if hold is None else np.asarray(hold, float)
        D = np.linalg.inv(base) @ world_from_object
        xi = np.concatenate([geometry.mat_to_rotvec(D[:3, :3]) * self._radius(), D[:3, 3]])
        xi = good @ (good.T @ xi)
        D = np.eye(4)
        D[:3, :3] = geometry.rotvec_to_mat(xi[:3] / self._radius())
        D[:3, 3] = xi[3:]
        return base @ D

    def _fit_jacobian(self, pts: np.ndarray, res) -> np.ndarray | None:
        """Point-to-plane ICP's Jacobian J (m, 6) of the fit ``res`` at its inliers: [p x n / r, n]
        per inlier (model frame, a twist about the frame origin, rotations scaled by the model's
        radius r); None with fewer than 6 inliers or a model without normals."""
        corr = np.asarray(res.correspondence_set)
        if len(corr) < 6 or not self.model.has_normals():
            return None
        A = np.asarray(res.transformation)  # camera -> object frame
        p = pts[corr[:, 0]] @ A[:3, :3].T + A[:3, 3]
        n = np.asarray(self.model.normals)[corr[:, 1]]
        return np.concatenate([np.cross(p, n) / self._radius(), n], axis=1)

    def _radius(self) -> float:
        return max(self._model_radius, 1e-3)

    def follow_grip(
        self, pts: np.ndarray, res, world_from_object: np.ndarray, grip: np.ndarray | None
    ) -> np.ndarray:
        """The fitted pose with its rotation about the axes the fit does not constrain taken from
        ``grip`` (world_from_object: the last fit that constrained every rotation, moved with the
        palm since; None: the fit as it is); sets ``weak_rotations`` to the number of such axes.

        A mug's body is a surface of revolution: while the fingers hide its handle, nothing the
        camera sees fixes its spin, and the tracker's model, which holds only the side seen so far,
        pulls ICP into spinning the newly seen side onto it (the synthetic mug spun 20-120 degrees
        in the hand, fitness 1, and was fused so). The rotational information of point-to-plane ICP
        with the translation free (the Schur complement S = H_rr - H_rt H_tt^-1 H_tr of H = sum
        J^T J, J = [p x n, n] per inlier, model frame, rotations scaled by the model's radius) has
        an eigenvalue below ``grip_ratio`` times H's largest along such an axis. About each such
        axis u the fit's rotation relative to ``grip`` is undone, about the pivot the fit's own
        compensating translation gives (v = -H_tt^-1 H_tr u, pivot = u x v / |u|^2: the mug's axis,
        not its frame origin), so the surface the points see stays where the fit put it. A grip that
        so turned puts the model's centre more than ``grip_tol_m`` from the fit's is not followed
        (``grip_followed`` False: the palm passes by, or the object turned in the fingers)."""
        self.grip_followed, self.grip_agrees = False, True
        J = self._fit_jacobian(pts, res)
        if J is None:
            return world_from_object
        H = J.T @ J
        Htt = H[3:, 3:] + 1e-12 * np.eye(3)
        G = np.linalg.solve(Htt, H[3:, :3])  # H_tt^-1 H_tr
        S = H[:3, :3] - H[:3, 3:] @ G
        w, U = np.linalg.eigh(0.5 * (S + S.T))
        weak = w < self.grip_ratio * np.linalg.eigvalsh(H).max()
        if self.grip_axes < 3:
            weak[self.grip_axes:] = False  # eigh: ascending, the weakest first
        self.weak_rotations = int(weak.sum())
        if not weak.any() or grip is None:
            return world_from_object
        grip = np.asarray(grip, float)
        D = np.linalg.inv(grip) @ world_from_object  # the fit relative to the grip, model frame
        phi = geometry.mat_to_rotvec(D[:3, :3])
        Uw = U[:, weak]
        a = Uw @ (Uw.T @ phi)  # the fit's rotation about the weak axes (rad)
        if np.linalg.norm(a) < 1e-9:
            return world_from_object
        # compensating translation (m) per unit scaled rotation, and the pivot of the combined turn
        v = -(G @ (Uw @ (Uw.T @ (phi * self._radius()))))
        c = np.cross(a, v) / float(a @ a)
        C = np.eye(4)  # rotation by -a about the axis through c (model frame)
        C[:3, :3] = geometry.rotvec_to_mat(-a)
        C[:3, 3] = c - C[:3, :3] @ c
        T = world_from_object @ C
        # the object moves with the palm: the pose so turned puts the model's centre where the grip
        # does (else the palm only passes by, or the object turned in the fingers)
        centre = self._model_pts.mean(axis=0)
        if np.linalg.norm((grip[:3, :3] - T[:3, :3]) @ centre + grip[:3, 3] - T[:3, 3]) > self.grip_tol:
            return world_from_object
        self.grip_followed = True
        off_deg = np.degrees(geometry.rot_angle_between(grip[:3, :3], T[:3, :3]))
        self.grip_agrees = off_deg <= self.grip_fuse_deg
        return T

    def carry(self, world_from_object: np.ndarray) -> None:
        """Take ``world_from_object`` as this frame's pose (the hand carried the object here): the
        next frame's prediction and ICP start from it; the model is left as it is."""
        self._prev, self.world_from_object = self.world_from_object, np.asarray(world_from_object, float).copy()

    def predict(self) -> np.ndarray:
        """Constant-velocity prediction of world_from_object (4, 4) for the next frame."""
        if self._prev is None:
            return self.world_from_object.copy()
        return _orthonormalise(self.world_from_object @ np.linalg.inv(self._prev) @ self.world_from_object)

    def free_space(self, world_from_object: np.ndarray) -> float:
        """Share of the model's points, at a pose, that the camera sees through: in the image, on a
        pixel with depth, and more than ``free_space_margin_m`` in front of the observed surface
        there. The visible points are matched by a wrong pose too (a curved or symmetric side fits
        several ways); the model's other parts then stand in space the camera sees empty. Points
        behind the observed surface (the object's far side, or hidden by the hand) are no evidence."""
        if self._depth is None or not len(self._model_pts):
            return 0.0
        P = self.camera_from_world @ world_from_object
        pc = self._model_pts @ P[:3, :3].T + P[:3, 3]
        pc = pc[pc[:, 2] > 1e-3]
        u, v = np.round(to_pixels(pc, self.K)).astype(int).T
        h, w = self._depth.shape
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        d = self._depth[v[inside], u[inside]]
        seen = d > 0
        if not seen.any():
            return 0.0
        return float(np.mean(d[seen] > pc[inside, 2][seen] + self.free_space_margin))

    def _pose(self, res) -> np.ndarray:
        """world_from_object (4, 4) of an ICP result (camera -> object)."""
        return self.world_from_camera @ np.linalg.inv(np.asarray(res.transformation))

    def _lowest(self, world_from_object: np.ndarray) -> float:
        """World z (m) of the model's lowest point at a pose (the table top is z = 0)."""
        W = world_from_object
        return float((self._model_pts @ W[:3, :3].T)[:, 2].min() + W[2, 3])

    def _matches(self, res) -> bool:
        return res.fitness >= self.min_fitness and res.inlier_rmse <= self.max_rmse

    def _ok(self, res) -> bool:
        if not self._matches(res):
            return False
        if self.max_below_table is None and self.max_free_space >= 1.0 or not len(self._model_pts):
            return True
        W = self._pose(res)
        if self.max_free_space < 1.0 and self.free_space(W) > self.max_free_space:
            return False
        # a fit that sinks the model into the table (world z = 0) is a wrong minimum, however well
        # the visible points match (the demo bottle set down swung 125 degrees, 5 cm into the table)
        return self.max_below_table is None or self._lowest(W) >= -self.max_below_table

    def _icp(self, src: o3d.geometry.PointCloud, world_from_object: np.ndarray, max_dist: float):
        """Point-to-plane ICP (Tukey kernel) of camera-frame points to the model from a pose guess."""
        init = np.linalg.inv(world_from_object) @ self.world_from_camera
        return o3d.pipelines.registration.registration_icp(src, self.model, max_dist, init, self.estimation,
                                                           self.criteria)

    def model_points_world(self, world_from_object: np.ndarray | None = None,
                           max_points: int = 400) -> np.ndarray:
        """Model surface points in world at a pose (default: the current one), for hand-object
        non-penetration."""
        W = self.world_from_object if world_from_object is None else world_from_object
        if W is None or len(self._model_pts) == 0:
            return np.zeros((0, 3))
        p = self._model_pts
        if len(p) > max_points:
            p = p[:: int(np.ceil(len(p) / max_points))]
        return geometry.transform_points(W, p)


def hidden_pose(
    hand_at_loss: np.ndarray, object_at_loss: np.ndarray, hand_now: np.ndarray, min_motion_m: float, reach_m: float
) -> np.ndarray | None:
    """world_from_object (4, 4) of an object hidden by the hand, or None (not hidden by it).

    At the first frame without a fit the object was at ``object_at_loss`` and the palm at
    ``hand_at_loss`` (world_from_*, 4 x 4). An object whose palm was within ``reach_m`` then is
    hidden by that hand: it stays where it was until the hand has moved ``min_motion_m`` (a grasp
    closes before it lifts), then moves with it (had it stayed, it would be in view where it was
    and ICP would find it there)."""
    if np.linalg.norm(object_at_loss[:3, 3] - hand_at_loss[:3, 3]) > reach_m:
        return None
    if np.linalg.norm(hand_now[:3, 3] - hand_at_loss[:3, 3]) < min_motion_m:
        return object_at_loss.copy()
    return hand_now @ np.linalg.inv(hand_at_loss) @ object_at_loss


def _orthonormalise(T: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(T[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    out = T.copy()
    out[:3, :3] = R
    return out
