"""Grasp synthesis by inverse kinematics: place finger pads and the palm on chosen surface points.

A grasp template (``grasps.py``) names, in the object frame, where each participating finger's
pad should touch the surface (point + outward normal) and optionally where the palm should lie.
``solve`` finds the 26-D hand pose (in the object frame) that puts each pad ``clearance`` metres
off its point with the pad facing the surface, keeps every capsule of the hand out of the object
(signed distance of the object mesh) and above the table, stays inside the joint ranges, and is
otherwise close to a relaxed hand. The generator then closes the fingers from there until they
touch (``take.py``): the IK only needs to bring the pads near their contacts.

Finger pad: the palmar side (local -z) of the distal phalanx, ``PAD_FRACTION`` along it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import trimesh
from scipy.optimize import least_squares

from hoic.hand import FINGERS, joint_ranges, kinematics

PAD_FRACTION = 0.6
PALM_HALF_THICKNESS = 0.0135  # hand.xml palm boxes: the palmar face is z = -0.0135


@dataclass(frozen=True)
class Contact:
    """A target on the object surface, object frame: point (3,) and unit outward normal (3,)."""

    point: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class GraspTargets:
    """What a grasp template asks of the IK (object frame).

    pads: finger index (0 index .. 4 thumb) -> Contact for that finger's pad.
    palm: Contact for the palm centre, or None (precision grasps keep the palm off).
    palm_axis: preferred direction of the hand's x axis (index -> little side), or None.
    relaxed: (20,) finger angles the free fingers tend to.
    """

    pads: dict[int, Contact]
    palm: Contact | None
    palm_axis: np.ndarray | None
    relaxed: np.ndarray


class GraspIK:
    """IK against one object mesh (object frame) and the table plane.

    Args:
        mesh: the object's true surface, metres, object frame.
        table: (4,) plane (n, d) in the object frame, n . p + d = height above the table.
    """

    def __init__(self, mesh: trimesh.Trimesh, table: np.ndarray):
        self.kin = kinematics()
        self.centre_of_mass = np.asarray(mesh.center_mass, float)  # uniform density, object frame
        self.ranges = joint_ranges()
        self.table = np.asarray(table, float)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
            o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)),
        )
        k = self.kin
        self._distal = np.array([k.body_names.index(f"{f}_distal") for f in FINGERS])
        self._pad_local, self._pad_radius = [], []
        for b in self._distal:
            c = int(np.flatnonzero(k.capsule_body == b)[0])
            self._pad_local.append(k.capsule_a[c] + PAD_FRACTION * (k.capsule_b[c] - k.capsule_a[c]))
            self._pad_radius.append(k.capsule_radius[c])
        self._pad_local = np.array(self._pad_local)
        self._pad_radius = np.array(self._pad_radius)
        # sample points along each capsule (sphere-swept: distance - radius)
        self._cap_t = np.linspace(0.0, 1.0, 4)
        # palmar face of the palm: a 4 x 4 grid
        gx, gy = np.meshgrid(np.linspace(-0.036, 0.036, 4), np.linspace(-0.036, 0.036, 4))
        self._palm_pts = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, -PALM_HALF_THICKNESS)], axis=1)

    def surface(self, centre: np.ndarray, direction: np.ndarray) -> Contact:
        """The surface point seen from outside along ``direction`` towards ``centre`` (object
        frame), with its outward normal: the contact a template means by 'that side'."""
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        origin = np.asarray(centre, float) + d * 0.5
        ray = np.concatenate([origin, -d]).astype(np.float32)[None]
        hit = self._scene.cast_rays(o3d.core.Tensor(ray))
        t = float(hit["t_hit"].numpy()[0])
        if not np.isfinite(t):
            raise ValueError(f"no surface along {d} from {centre}")
        n = hit["primitive_normals"].numpy()[0].astype(float)
        n /= np.linalg.norm(n)
        if np.dot(n, d) < 0:  # triangle winding: make the normal point outwards (towards the ray)
            n = -n
        return Contact(origin - d * t, n)

    def sdf(self, p: np.ndarray) -> np.ndarray:
        """Signed distance (m, negative inside) of object-frame points (..., 3)."""
        flat = np.asarray(p, np.float32).reshape(-1, 3)
        d = self._scene.compute_signed_distance(o3d.core.Tensor(flat)).numpy()
        return d.reshape(np.shape(p)[:-1]).astype(float)

    def features(self, poses: np.ndarray) -> dict[str, np.ndarray]:
        """Pads, pad normals, palm centre/normal/axis and collision probes for poses (B, 26)."""
        fk = self.kin.forward(poses)
        R = fk.body_rot[:, self._distal]
        pads = fk.body_pos[:, self._distal] + np.einsum("bkij,kj->bki", R, self._pad_local)
        a, b, rad = self.kin.capsules_world(fk)
        probes = a[:, :, None, :] + self._cap_t[None, None, :, None] * (b - a)[:, :, None, :]
        Rp, pp = fk.body_rot[:, 0], fk.body_pos[:, 0]
        palm_pts = pp[:, None, :] + np.einsum("bij,kj->bki", Rp, self._palm_pts)
        return {
            "pads": pads,
            "pad_normals": -R[..., 2],
            "palm_centre": pp - PALM_HALF_THICKNESS * Rp[..., 2],
            "palm_normal": -Rp[..., 2],
            "palm_axis": Rp[..., 0],
            "probes": probes,
            "probe_radius": rad,
            "palm_pts": palm_pts,
        }

    def residuals(self, poses: np.ndarray, tg: GraspTargets, clearance: float) -> np.ndarray:
        """(B, R) weighted residuals (metres-equivalent) for poses (B, 26)."""
        f = self.features(poses)
        res = []
        for k, c in tg.pads.items():
            goal = c.point + c.normal * (self._pad_radius[k] + clearance)
            res.append(f["pads"][:, k] - goal)
            res.append(0.015 * (f["pad_normals"][:, k] + c.normal))
        if tg.palm is not None:
            res.append(f["palm_centre"] - (tg.palm.point + tg.palm.normal * clearance))
            res.append(0.03 * (f["palm_normal"] + tg.palm.normal))
        if tg.palm_axis is not None:
            res.append(0.01 * (f["palm_axis"] - tg.palm_axis))
        # collision: capsules and palm outside the object (with clearance) and above the table
        B = len(poses)
        probes = f["probes"].reshape(B, -1, 3)
        rad = np.repeat(f["probe_radius"], len(self._cap_t))[None, :]
        pts = np.concatenate([probes, f["palm_pts"]], axis=1)
        rr = np.concatenate([rad, np.zeros((1, f["palm_pts"].shape[1]))], axis=1)
        sd = self.sdf(pts) - rr
        res.append(3.0 * np.maximum(0.0, 0.6 * clearance - sd))
        above = pts @ self.table[:3] + self.table[3] - rr
        res.append(3.0 * np.maximum(0.0, 0.005 - above))
        fingers = poses[:, 6:]
        res.append(0.004 * (fingers - tg.relaxed))
        # keep the root rotation well inside the ball joint's limit (hand.xml: 3 rad)
        res.append(0.2 * np.maximum(0.0, np.linalg.norm(poses[:, 3:6], axis=1, keepdims=True) - 2.3))
        return np.concatenate([r.reshape(B, -1) for r in res], axis=1)

    def solve(
        self, tg: GraspTargets, init: list[np.ndarray], clearance: float = 0.003, max_nfev: int = 60
    ) -> tuple[np.ndarray, float]:
        """Best pose (26,) over the initial guesses and its worst pad/palm distance error (m)."""
        lo, hi = self.ranges[:, 0].copy(), self.ranges[:, 1].copy()
        lo[:3], hi[:3] = -0.5, 0.5

        def fun(x):
            return self.residuals(x[None], tg, clearance)[0]

        def jac(x):
            h = 1e-6
            X = np.repeat(x[None], len(x) + 1, axis=0)
            X[1:] += np.eye(len(x)) * h
            r = self.residuals(X, tg, clearance)
            return ((r[1:] - r[0]) / h).T

        best, best_cost = None, np.inf
        for x0 in init:
            x0 = np.clip(x0, lo + 1e-6, hi - 1e-6)
            sol = least_squares(fun, x0, jac=jac, bounds=(lo, hi), max_nfev=max_nfev, method="trf")
            if sol.cost < best_cost:
                best, best_cost = sol.x, sol.cost
        return best, self.placement_error(best, tg, clearance)

    def press_directions(self, pose: np.ndarray, tg: GraspTargets, damping: float = 1e-4) -> np.ndarray:
        """(5, 4) joint-space direction per finger that moves its pad 1 m into its contact
        (along -normal), from the pad Jacobian (damped least squares); zeros for fingers without
        a target. Used to close the fingers and to set the grip force (virtual work:
        a torque kp * d * dq presses the pad with about kp * d * |dq|^2 newtons)."""
        out = np.zeros((5, 4))
        h = 1e-6
        X = np.repeat(pose[None], 21, axis=0)
        X[1:, 6:] += np.eye(20) * h
        pads = self.features(X)["pads"]
        for k, c in tg.pads.items():
            J = (pads[1 + 4 * k : 5 + 4 * k, k] - pads[0, k]).T / h  # (3, 4)
            v = -c.normal
            out[k] = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(3), v)
        return out

    def placement_error(self, pose: np.ndarray, tg: GraspTargets, clearance: float) -> float:
        """Worst distance (m) of a pad or the palm from its goal, or of a penetration."""
        f = self.features(pose[None])
        err = [0.0]
        for k, c in tg.pads.items():
            goal = c.point + c.normal * (self._pad_radius[k] + clearance)
            err.append(float(np.linalg.norm(f["pads"][0, k] - goal)))
        if tg.palm is not None:
            err.append(
                float(np.linalg.norm(f["palm_centre"][0] - (tg.palm.point + tg.palm.normal * clearance)))
            )
        probes = f["probes"].reshape(-1, 3)
        rad = np.repeat(f["probe_radius"], len(self._cap_t))
        err.append(float(max(0.0, -(self.sdf(probes) - rad).min())))
        return max(err)
