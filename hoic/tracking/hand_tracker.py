"""Articulated hand tracking: the capsule hand fitted to each depth frame by Levenberg-Marquardt
(Sec. 4.1: kinematic estimator, after SingleDepth's model-fitting tracker, Zhang et al. 2021).

Energy of a pose q (all terms squared, in metres or radians, each averaged over its own points):

    E(q) = w_data  mean_i rho(d(p_i; q))^2             data: observed hand points p_i to the model surface
         + w_free  mean_m rho(f_m(q))^2                free space: the model must not sit where the camera
                                                       sees through (off the hand silhouette, or in front
                                                       of the measured depth)
         + w_pen   mean_o min(0, d(o_j; q))^2          hand-object non-penetration (object model points o_j)
         + w_limit |q - clip(q)|^2                     joint limits (hoic.hand.joint_ranges)
         + |W_t (q - q_prev)|^2 + w_prior |q_f|^2      temporal prior, weak open-hand prior on fingers

d is the signed distance to the capsule hand (``CapsuleHand``), rho the Huber weighting. Each
iteration linearises every term with analytic Jacobians, solves the 26 x 26 normal equations and
takes the LM step (rejected steps raise the damping). Few iterations per frame, warm-started from the
previous frame: the cost is a few hundred point-to-capsule distances per iteration.

Initialisation follows the capture protocol (docs/synth.md, "Capture protocol"): an open, still hand, palm
towards the camera, fingers up. A fit whose residual or inlier share is poor is flagged *lost*; the
tracker then re-initialises from the protocol pose and from the last good pose moved to the observed
hand, and keeps whichever explains the points best.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from hoic import geometry
from hoic.camera import from_pixels, to_pixels
from hoic.hand import NUM_DOF
from hoic.tracking.hand_model import CapsuleHand, HandState, mat_to_rotvec, rotvec_to_mat

# Where the visible points of an open hand in the protocol pose lie, in the hand frame (m):
# the palm's front (palmar, -z) face and the fingers above it (+y).
_PROTOCOL_CENTROID_HAND = np.array([0.0, 0.035, -0.012])


@dataclass
class HandObservation:
    """What the hand fit sees of one frame (processing resolution, world frame).

    points (N, 3): observed hand points; depth (H, W) m; dt (H, W): distance (pixels) to the nearest
    pixel that is or may be hand (hand mask, or no depth with the hand's colour); occluder (H, W)
    bool: pixels of the object (may hide the hand); object_points (M, 3): object model surface
    points in world (non-penetration), may be empty."""

    points: np.ndarray
    depth: np.ndarray
    dt: np.ndarray
    occluder: np.ndarray
    object_points: np.ndarray


@dataclass
class FitResult:
    pose: np.ndarray
    energy: float
    residual: float  # median |d| of the observed points, m
    inlier_frac: float  # share of observed points within outlier_m of the model
    num_points: int


class HandTracker:
    """Stateful frame-to-frame hand tracker (see module docstring). Keyword arguments = the
    ``tracking.hand`` config section."""

    def __init__(
        self,
        K: np.ndarray,
        world_from_camera: np.ndarray,
        *,
        num_points: int = 256,
        iterations: int = 4,
        init_iterations: int = 40,
        huber_m: float = 0.005,
        outlier_m: float = 0.03,
        w_data: float = 1.0,
        w_free: float = 0.5,
        free_margin_m: float = 0.01,
        w_penetration: float = 2.0,
        w_limit: float = 1.0,
        w_temporal_trans: float = 0.04,
        w_temporal_rot: float = 1e-4,
        w_temporal_finger: float = 3e-6,
        w_prior: float = 1e-8,
        retry_residual_m: float = 0.0025,
        lost_residual_m: float = 0.004,
        lost_inlier_frac: float = 0.7,
        lost_min_points: int = 60,
        seed: int = 0,
    ):
        self.model = CapsuleHand()
        self.K = np.asarray(K, float)
        self.world_from_camera = np.asarray(world_from_camera, float)
        self.cam_from_world = np.linalg.inv(self.world_from_camera)
        self.cam_center = self.world_from_camera[:3, 3]
        self.num_points = num_points
        self.iterations = iterations
        self.init_iterations = init_iterations
        self.huber = huber_m
        self.outlier = outlier_m
        self.w_data, self.w_free, self.w_pen, self.w_limit = w_data, w_free, w_penetration, w_limit
        self.free_margin = free_margin_m
        self.w_temporal = np.r_[
            np.full(3, w_temporal_trans), np.full(3, w_temporal_rot), np.full(NUM_DOF - 6, w_temporal_finger)
        ]
        self.w_prior = w_prior
        self.retry_residual = retry_residual_m
        self.lost_residual, self.lost_inlier, self.lost_min_points = (
            lost_residual_m,
            lost_inlier_frac,
            lost_min_points,
        )
        self.rng = np.random.default_rng(seed)
        self.pose: np.ndarray | None = None  # last good pose
        self._before: np.ndarray | None = None  # the good pose of the frame before it

    # ---------------------------------------------------------------------------- observation
    def observe(
        self,
        depth: np.ndarray,
        hand: np.ndarray,
        occluder: np.ndarray,
        object_points: np.ndarray | None = None,
        maybe_hand: np.ndarray | None = None,
    ) -> HandObservation:
        """Build the fit's inputs from a segmented frame (masks and depth at processing size).
        ``maybe_hand``: pixels that may show the hand without depth (``Segmentation.hand_no_depth``);
        any other pixel off the hand mask is free space for the model, with or without depth."""
        v, u = np.nonzero(hand & (depth > 0))
        if len(v) > self.num_points:
            pick = self.rng.choice(len(v), self.num_points, replace=False)
            v, u = v[pick], u[pick]
        pc = from_pixels(u, v, depth[v, u].astype(float), self.K)
        pts = geometry.transform_points(self.world_from_camera, pc)
        may = hand if maybe_hand is None else hand | maybe_hand
        src = np.where(may, 0, 255).astype(np.uint8)
        dt = cv2.distanceTransform(src, cv2.DIST_L2, 3)
        op = np.zeros((0, 3)) if object_points is None else np.asarray(object_points, float)
        return HandObservation(pts, depth, dt, occluder, op)

    # ------------------------------------------------------------------------------- residuals
    def _terms(self, st: HandState, obs: HandObservation, prev: np.ndarray | None):
        """Stacked weighted residuals r (R,) and Jacobian J (R, 26), E = sum r^2, and the signed
        distances (N,) of the observed points to the model."""
        m = self.model
        rs, Js = [], []
        # data: observed points -> model surface, Huber-weighted, far outliers ignored
        p = obs.points
        d_obs = np.zeros(0)
        if len(p):
            d, k, s, n = m.signed_distance(st, p)
            d_obs = d
            ok = np.abs(d) < self.outlier
            if ok.any():
                d, k, s, n = d[ok], k[ok], s[ok], n[ok]
                w = np.sqrt(self.w_data / len(p) * np.minimum(1.0, self.huber / np.maximum(np.abs(d), 1e-9)))
                rs.append(w * d)
                Js.append(-w[:, None] * m.directional_jacobian(st, s, m.prim_body[k], n))
        # free space: model samples must not sit in front of what the camera sees
        r_f, J_f = self._free_space(st, obs)
        if len(r_f):
            rs.append(r_f)
            Js.append(J_f)
        # non-penetration: object model points must be outside the hand
        o = obs.object_points
        if len(o):
            # only points near the hand can be inside it: a box around the capsules, 1.5 cm wider
            ends = np.concatenate([st.cap_a, st.cap_b, st.box_c[None] - 0.045, st.box_c[None] + 0.045])
            lo, hi = ends.min(axis=0) - 0.015, ends.max(axis=0) + 0.015
            near = np.all((o > lo) & (o < hi), axis=1)
            if near.any():
                d, k, s, n = m.signed_distance(st, o[near])
                pen = d < 0
                if pen.any():
                    w = np.sqrt(self.w_pen / max(near.sum(), 1))
                    rs.append(w * d[pen])
                    Js.append(-w * m.directional_jacobian(st, s[pen], m.prim_body[k[pen]], n[pen]))
        # joint limits, temporal prior, weak open-hand prior
        q = st.pose
        viol = q - np.clip(q, m.lower, m.upper)
        eye = np.eye(NUM_DOF)
        rs.append(np.sqrt(self.w_limit) * viol)
        Js.append(np.sqrt(self.w_limit) * eye * (viol != 0))
        if prev is not None:
            dq = q - prev
            dq[3:6] = mat_to_rotvec(rotvec_to_mat(q[3:6]) @ rotvec_to_mat(prev[3:6]).T)
            wt = np.sqrt(self.w_temporal)
            rs.append(wt * dq)
            Js.append(np.diag(wt))
        wp = np.sqrt(self.w_prior)
        rs.append(wp * q[6:])
        Js.append(wp * eye[6:])
        return np.concatenate(rs), np.concatenate(Js), d_obs

    def _free_space(self, st: HandState, obs: HandObservation):
        m = self.model
        cen, rad, body = m.surface_samples(st)
        view = cen - self.cam_center
        front = cen - rad[:, None] * view / np.linalg.norm(view, axis=1, keepdims=True)
        xc = geometry.transform_points(self.cam_from_world, front)
        Z = xc[:, 2]
        h, w = obs.depth.shape
        fx, fy = self.K[0, 0], self.K[1, 1]
        # NaN (behind the camera) -> pixel -1, outside the image
        ui, vi = np.round(np.nan_to_num(to_pixels(xc, self.K), nan=-1.0)).astype(int).T
        inside = (Z > 0.05) & (ui >= 1) & (ui < w - 1) & (vi >= 1) & (vi < h - 1)
        if not inside.any():
            return np.zeros(0), np.zeros((0, NUM_DOF))
        idx = np.flatnonzero(inside)
        ui, vi = ui[idx], vi[idx]
        D = obs.depth[vi, ui]
        dtv = obs.dt[vi, ui]
        Zi = Z[idx]
        # (a) off the silhouette, with the measured surface behind the model: pull into the silhouette
        occluded = obs.occluder[vi, ui] & (D < Zi + self.free_margin)
        off = (dtv > 0) & ~occluded
        # (b) on the silhouette but in front of the measured depth: push back
        ahead = (dtv == 0) & (D > 0) & (Zi < D - self.free_margin)
        R_cw = self.cam_from_world[:3, :3]
        n_all = len(idx)
        rs, Js = [], []
        if off.any():
            j = np.flatnonzero(off)
            g = (
                np.stack(
                    [
                        obs.dt[vi[j], ui[j] + 1] - obs.dt[vi[j], ui[j] - 1],
                        obs.dt[vi[j] + 1, ui[j]] - obs.dt[vi[j] - 1, ui[j]],
                    ],
                    1,
                )
                * 0.5
            )
            scale = Zi[j] / fx
            r = dtv[j] * scale
            X, Y, Zj = xc[idx[j], 0], xc[idx[j], 1], Zi[j]
            # d(pixel)/d(camera point), then gradient of the distance field along it
            dcam = (
                np.stack(
                    [g[:, 0] * fx / Zj, g[:, 1] * fy / Zj, -(g[:, 0] * fx * X + g[:, 1] * fy * Y) / Zj**2], 1
                )
                * scale[:, None]
            )
            dir_w = dcam @ R_cw  # row vectors: world-frame direction of the gradient
            wgt = np.sqrt(self.w_free / n_all * np.minimum(1.0, self.huber / np.maximum(r, 1e-9)))
            rs.append(wgt * r)
            Js.append(wgt[:, None] * m.directional_jacobian(st, front[idx[j]], body[idx[j]], dir_w))
        if ahead.any():
            j = np.flatnonzero(ahead)
            r = (D[j] - self.free_margin) - Zi[j]
            wgt = np.sqrt(self.w_free / n_all * np.minimum(1.0, self.huber / np.maximum(r, 1e-9)))
            zdir = np.broadcast_to(R_cw[2], (len(j), 3))
            rs.append(wgt * r)
            Js.append(-wgt[:, None] * m.directional_jacobian(st, front[idx[j]], body[idx[j]], zdir))
        if not rs:
            return np.zeros(0), np.zeros((0, NUM_DOF))
        return np.concatenate(rs), np.concatenate(Js)

    # ------------------------------------------------------------------------------------- fit
    def fit(
        self,
        obs: HandObservation,
        pose0: np.ndarray,
        prev: np.ndarray | None,
        iterations: int,
        rigid: bool = False,
    ) -> FitResult:
        """Levenberg-Marquardt from pose0; ``prev`` anchors the temporal prior (None: no prior);
        ``rigid`` keeps the finger angles fixed (coarse alignment before the full fit)."""
        m = self.model
        q = m.apply_step(np.asarray(pose0, float), np.zeros(NUM_DOF))
        st = m.forward(q)
        r, J, d_obs = self._terms(st, obs, prev)
        E = float(r @ r)
        lam = 1e-3
        for _ in range(iterations):
            H = J.T @ J
            g = J.T @ r
            if rigid:
                H[6:, :] = 0.0
                H[:, 6:] = 0.0
                g[6:] = 0.0
            H[np.diag_indices(NUM_DOF)] += lam * np.diag(H) + 1e-12
            try:
                step = -np.linalg.solve(H, g)
            except np.linalg.LinAlgError:
                break
            # keep each step local: at most 2 cm of translation and 0.3 rad of any rotation
            step[:3] *= min(1.0, 0.02 / max(np.linalg.norm(step[:3]), 1e-12))
            step[3:] *= min(1.0, 0.3 / max(np.abs(step[3:]).max(), 1e-12))
            q_new = m.apply_step(q, step)
            q_new[6:] = np.clip(q_new[6:], m.lower[6:], m.upper[6:])
            st_new = m.forward(q_new)
            r_new, J_new, d_new = self._terms(st_new, obs, prev)
            E_new = float(r_new @ r_new)
            if E_new < E:
                q, st, r, J, E, d_obs = q_new, st_new, r_new, J_new, E_new, d_new
                lam = max(lam * 0.3, 1e-6)
                if np.linalg.norm(step[:3]) < 2e-4 and np.abs(step[3:]).max() < 2e-3:
                    break  # converged: further iterations would not move the model
            else:
                lam *= 10.0
        if len(obs.points) == 0:
            return FitResult(q, E, np.inf, 0.0, 0)
        d = np.abs(d_obs)
        return FitResult(q, E, float(np.median(d)), float(np.mean(d < self.outlier)), len(obs.points))

    def is_lost(self, fr: FitResult) -> bool:
        return (
            fr.num_points < self.lost_min_points
            or fr.residual > self.lost_residual
            or fr.inlier_frac < self.lost_inlier
        )

    # --------------------------------------------------------------------------- initialisation
    def protocol_pose(self, points: np.ndarray) -> np.ndarray:
        """Capture-protocol start pose for observed hand points: open hand, fingers up (world z),
        palm towards the camera, placed so its visible surface centroid meets the points'."""
        y = np.array([0.0, 0.0, 1.0])
        z = points.mean(axis=0) - self.cam_center  # dorsal side away from the camera
        z = z - z @ y * y
        z /= max(np.linalg.norm(z), 1e-9)
        R = np.stack([np.cross(y, z), y, z], axis=1)
        q = np.zeros(NUM_DOF)
        q[3:6] = geometry.mat_to_rotvec(R)
        q[:3] = points.mean(axis=0) - R @ _PROTOCOL_CENTROID_HAND
        return q

    def initialize(self, obs: HandObservation, hypotheses: list[np.ndarray]) -> FitResult | None:
        """Rigidly align each hypothesis (and yaw variants about the vertical through the observed
        points), then fully fit the best two without temporal prior; keep the lower energy."""
        if len(obs.points) < self.lost_min_points:
            return None
        c = obs.points.mean(axis=0)
        rigid = []
        for h0 in hypotheses:
            for yaw in (0.0, -0.3, 0.3, -0.6, 0.6):
                h = h0.copy()
                Rz = geometry.rotvec_to_mat(np.array([0.0, 0.0, yaw]))
                h[3:6] = geometry.mat_to_rotvec(Rz @ geometry.rotvec_to_mat(h[3:6]))
                h[:3] = c + Rz @ (h[:3] - c)
                rigid.append(self.fit(obs, h, None, self.init_iterations // 2, rigid=True))
        rigid.sort(key=lambda fr: fr.energy)
        full = [self.fit(obs, fr.pose, None, self.init_iterations) for fr in rigid[:2]]
        return min(full, key=lambda fr: fr.energy)

    def step(
        self, obs: HandObservation, allow_protocol: bool
    ) -> tuple[np.ndarray | None, FitResult | None, bool]:
        """Track one frame. Returns (pose or None if never found, fit, lost)."""
        fr = None
        if self.pose is not None:
            pred = self.predict()
            fr = self.fit(obs, pred, pred, self.iterations)
            if fr.residual > self.retry_residual and len(obs.points) >= self.lost_min_points:
                # a poor fit (fast motion, a finger in a wrong basin): more iterations from where it
                # ended, and a fresh fit that first aligns the rigid hand; the lowest energy wins
                more = self.fit(obs, fr.pose, pred, 2 * self.iterations)
                rigid = self.fit(obs, pred, pred, self.iterations, rigid=True)
                fresh = self.fit(obs, rigid.pose, pred, 2 * self.iterations)
                fr = min((fr, more, fresh), key=lambda f: f.energy)
            if not self.is_lost(fr):
                self._accept(fr.pose)
                return fr.pose, fr, False
        hyps = []
        if len(obs.points) >= self.lost_min_points:
            if allow_protocol or self.pose is None:
                hyps.append(self.protocol_pose(obs.points))
            if self.pose is not None:  # last good pose and its prediction, moved onto the observed hand
                for h in (self.pose.copy(), self.predict()):
                    h[:3] += obs.points.mean(axis=0) - self.model.forward(h).body_pos.mean(axis=0)
                    hyps.append(h)
        fr2 = self.initialize(obs, hyps) if hyps else None
        self._before = None  # after a loss there is no velocity to extrapolate
        if fr2 is not None and not self.is_lost(fr2):
            self._accept(fr2.pose)
            return fr2.pose, fr2, False
        best = fr2 if fr is None or (fr2 is not None and fr2.energy < fr.energy) else fr
        return self.pose, best, True

    def _accept(self, pose: np.ndarray) -> None:
        self._before, self.pose = self.pose, pose

    def predict(self) -> np.ndarray:
        """Constant-velocity prediction from the last two good poses (half the velocity for the
        fingers, whose motion reverses often): the warm start and the temporal prior's anchor, so
        the prior penalises acceleration rather than motion."""
        q = self.pose
        if self._before is None:
            return q.copy()
        p = q.copy()
        p[:3] += q[:3] - self._before[:3]
        dR = rotvec_to_mat(q[3:6]) @ rotvec_to_mat(self._before[3:6]).T
        p[3:6] = mat_to_rotvec(dR @ rotvec_to_mat(q[3:6]))
        p[6:] += 0.5 * (q[6:] - self._before[6:])
        p[6:] = np.clip(p[6:], self.model.lower[6:], self.model.upper[6:])
        return p
