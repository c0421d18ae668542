"""The capsule hand as the tracker sees it: single-pose forward kinematics with joint frames,
analytic point Jacobians, and signed distances to the model surface (Sec. 4.1, kinematic
estimator: the paper's SingleDepth fits a sphere-mesh hand to depth; we fit the project's own
capsule hand, ``hoic/hand/hand.xml``, the same model the simulator controls).

It is a second, faster view of ``hoic.hand.HandKinematics`` (same kinematic tree read from the same
MJCF; the tests check that both agree to 1e-9 m): the tracker evaluates one pose at a time many
times per frame, so it uses 3x3 Rodrigues products instead of batched scipy rotations and keeps the
world axis and anchor of every degree of freedom, which the Gauss-Newton steps need.

Parameterisation of a Gauss-Newton step ``delta`` (26,): root translation (m), a *world-frame*
rotation increment of the root (rad, applied on the left: R <- exp(delta[3:6]) R, so no
rotation-vector singularity enters the Jacobian) and finger joint increments (rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hoic import geometry
from hoic.hand import (
    DOF_NAMES,
    FINGERTIP_SITES,
    NUM_DOF,
    ROOT_ROT_LIMIT,
    collision_primitives,
    hand_bodies,
    load_hand_model,
)

_SLIDE, _HINGE, _ROT = 0, 1, 2


_LEVI_CIVITA = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[_i, _j, _k], _LEVI_CIVITA[_i, _k, _j] = 1.0, -1.0
_SKEW = -_LEVI_CIVITA.transpose(2, 0, 1).reshape(3, 9)  # axis @ _SKEW = [axis]x, flattened


def _rodrigues(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3) about unit axes (n, 3) by angles (n,) (rad):
    R = cos I + sin [a]x + (1 - cos) a a^T."""
    c, s = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
    K = (axis @ _SKEW).reshape(-1, 3, 3)
    return c * np.eye(3) + s * K + (1.0 - c) * (axis[:, :, None] * axis[:, None, :])


def rotvec_to_mat(r: np.ndarray) -> np.ndarray:
    """One rotation vector (3,) -> (3, 3) (Rodrigues; a scalar-speed twin of hoic.geometry's)."""
    a = float(np.linalg.norm(r))
    if a < 1e-12:
        return np.eye(3)
    return _rodrigues((r / a)[None], np.array([a]))[0]


def mat_to_rotvec(R: np.ndarray) -> np.ndarray:
    """One rotation matrix (3, 3) -> rotation vector (3,), angle in [0, pi]."""
    c = np.clip((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5, -1.0, 1.0)
    a = np.arccos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if a < 1e-6:
        return 0.5 * w
    if a > np.pi - 1e-3:  # near pi the antisymmetric part vanishes: use the symmetric part
        return geometry.mat_to_rotvec(R)
    return w * (a / (2.0 * np.sin(a)))


@dataclass
class HandState:
    """Kinematic state of one pose, world frame, metres.

    body_pos (B, 3), body_rot (B, 3, 3); dof_axis / dof_anchor (26, 3): world axis and a point on
    it per degree of freedom (root rotation columns: world x, y, z through the root);
    cap_a / cap_b (C, 3) capsule end points; box_c (3,), box_R (3, 3): the palm box; tips (5, 3).
    """

    pose: np.ndarray
    body_pos: np.ndarray
    body_rot: np.ndarray
    dof_axis: np.ndarray
    dof_anchor: np.ndarray
    cap_a: np.ndarray
    cap_b: np.ndarray
    box_c: np.ndarray
    box_R: np.ndarray
    tips: np.ndarray


class CapsuleHand:
    """Capsule + palm-box hand for model fitting. Primitive index k < C is capsule k, k = C the palm."""

    def __init__(self, model: mujoco.MjModel | None = None):
        m = model if model is not None else load_hand_model()
        ids = hand_bodies(m)
        local = {b: i for i, b in enumerate(ids)}
        self.num_bodies = len(ids)
        self.parent = np.array([local.get(int(m.body_parentid[b]), -1) for b in ids])
        self.body_offset = np.array([m.body_pos[b] for b in ids])
        self.body_rot0 = np.array([geometry.quat_to_mat(m.body_quat[b]) for b in ids])
        col = {n: i for i, n in enumerate(DOF_NAMES)}
        self.joints: list[list[tuple[int, np.ndarray, np.ndarray, int]]] = []
        for b in ids:
            js = []
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                t = int(m.jnt_type[j])
                kind = {
                    int(mujoco.mjtJoint.mjJNT_SLIDE): _SLIDE,
                    int(mujoco.mjtJoint.mjJNT_HINGE): _HINGE,
                    int(mujoco.mjtJoint.mjJNT_BALL): _ROT,
                }[t]
                c = col["root_rot_x"] if kind == _ROT else col[m.joint(j).name]
                js.append((kind, m.jnt_axis[j].copy(), m.jnt_pos[j].copy(), c))
            self.joints.append(js)
        # dof_mask[b, j]: degree of freedom j moves body b (j acts on b or one of its ancestors)
        self.dof_mask = np.zeros((self.num_bodies, NUM_DOF), bool)
        for b in range(self.num_bodies):
            a = b
            while a >= 0:
                for kind, _, _, c in self.joints[a]:
                    self.dof_mask[b, c : c + (3 if kind == _ROT else 1)] = True
                a = self.parent[a]
        chains = [[c for c in np.flatnonzero(self.dof_mask[b]) if c >= 6] for b in range(self.num_bodies)]
        L = max(len(ch) for ch in chains)
        self._chain_cols = np.array([ch + [-1] * (L - len(ch)) for ch in chains])
        caps, boxes = collision_primitives(m, local)
        self.cap_body = np.array([c[0] for c in caps])
        self.cap_a_local = np.array([c[1] for c in caps])
        self.cap_b_local = np.array([c[2] for c in caps])
        self.cap_radius = np.array([c[3] for c in caps])
        self.num_capsules = len(caps)
        # The palm's boxes tile one box (hand.xml: 4 boxes of half-size .02 x .02 x .0135): fit it whole.
        lo = np.min([p - h for _, p, _, h in boxes], axis=0)
        hi = np.max([p + h for _, p, _, h in boxes], axis=0)
        self.box_body = boxes[0][0]
        self.box_center_local = (lo + hi) / 2
        self.box_half = (hi - lo) / 2
        self.prim_body = np.r_[self.cap_body, self.box_body]
        self.tip_body = np.array([local[int(m.site_bodyid[m.site(s).id])] for s in FINGERTIP_SITES])
        self.tip_local = np.array([m.site_pos[m.site(s).id] for s in FINGERTIP_SITES])
        self._levels = self._build_levels()
        self.lower = np.full(NUM_DOF, -np.inf)
        self.upper = np.full(NUM_DOF, np.inf)
        for i, name in enumerate(DOF_NAMES[6:], start=6):
            self.lower[i], self.upper[i] = m.jnt_range[m.joint(name).id]


    # ------------------------------------------------------------------------------ kinematics
    def forward(self, pose: np.ndarray) -> HandState:
        """Forward kinematics of one pose (26,). The root body goes first; then the finger bodies
        level by level (all proximal phalanges at once, ...), each level one batched product."""
        q = np.asarray(pose, float)
        B = self.num_bodies
        P = np.zeros((B, 3))
        R = np.zeros((B, 3, 3))
        axis_w = np.zeros((NUM_DOF, 3))
        anchor_w = np.zeros((NUM_DOF, 3))
        p, Rb = self.body_offset[0].copy(), self.body_rot0[0].copy()
        for kind, axis, jpos, c in self.joints[0]:
            if kind == _SLIDE:
                a = Rb @ axis
                axis_w[c], anchor_w[c] = a, p
                p = p + a * q[c]
                continue
            anchor = p + Rb @ jpos
            if kind == _HINGE:
                axis_w[c], anchor_w[c] = Rb @ axis, anchor
                Rb = Rb @ _rodrigues(axis[None], q[c : c + 1])[0]
            else:
                axis_w[c : c + 3] = np.eye(3)
                anchor_w[c : c + 3] = anchor
                Rb = Rb @ rotvec_to_mat(q[c : c + 3])
            p = anchor - Rb @ jpos
        P[0], R[0] = p, Rb
        for bodies, parents, axes, jpos, cols in self._levels:
            p = P[parents] + np.einsum("nij,nj->ni", R[parents], self.body_offset[bodies])
            Rb = R[parents] @ self.body_rot0[bodies]
            for j in range(axes.shape[1]):
                anchor = p + np.einsum("nij,nj->ni", Rb, jpos[:, j])
                axis_w[cols[:, j]] = np.einsum("nij,nj->ni", Rb, axes[:, j])
                anchor_w[cols[:, j]] = anchor
                Rb = Rb @ _rodrigues(axes[:, j], q[cols[:, j]])
                p = anchor - np.einsum("nij,nj->ni", Rb, jpos[:, j])
            P[bodies], R[bodies] = p, Rb
        Rc = R[self.cap_body]
        cap_a = P[self.cap_body] + np.einsum("kij,kj->ki", Rc, self.cap_a_local)
        cap_b = P[self.cap_body] + np.einsum("kij,kj->ki", Rc, self.cap_b_local)
        box_R = R[self.box_body]
        box_c = P[self.box_body] + box_R @ self.box_center_local
        tips = P[self.tip_body] + np.einsum("kij,kj->ki", R[self.tip_body], self.tip_local)
        return HandState(q.copy(), P, R, axis_w, anchor_w, cap_a, cap_b, box_c, box_R, tips)

    def _build_levels(self) -> list:
        """Group the non-root bodies by depth in the tree; bodies of one level must carry the same
        number of hinge joints (true of hand.xml: 2 at the proximal phalanges, then 1)."""
        depth = np.zeros(self.num_bodies, int)
        for b in range(1, self.num_bodies):
            depth[b] = depth[self.parent[b]] + 1
        levels = []
        for lv in range(1, depth.max() + 1):
            bodies = np.flatnonzero(depth == lv)
            nj = {len(self.joints[b]) for b in bodies}
            kinds = {k for b in bodies for k, *_ in self.joints[b]}
            if len(nj) != 1 or kinds - {_HINGE}:
                raise ValueError(
                    "CapsuleHand needs hinge-only finger bodies with equal joint counts per level"
                )
            axes = np.array([[a for _, a, _, _ in self.joints[b]] for b in bodies])
            jpos = np.array([[p for _, _, p, _ in self.joints[b]] for b in bodies])
            cols = np.array([[c for *_, c in self.joints[b]] for b in bodies])
            levels.append((bodies, self.parent[bodies], axes, jpos, cols))
        return levels

    def point_jacobian(self, st: HandState, x: np.ndarray, body: np.ndarray) -> np.ndarray:
        """d x / d delta for body-fixed world points x (N, 3) on bodies (N,): (N, 3, 26)."""
        axis = st.dof_axis[None]  # (1, 26, 3)
        lever = x[:, None, :] - st.dof_anchor[None]  # (N, 26, 3)
        J = np.cross(axis, lever)
        J[:, :3] = axis[:, :3]  # slides translate
        J *= self.dof_mask[body][:, :, None]
        return np.swapaxes(J, 1, 2)

    def directional_jacobian(
        self, st: HandState, x: np.ndarray, body: np.ndarray, n: np.ndarray
    ) -> np.ndarray:
        """n . d x / d delta for body-fixed points x (N, 3) moving along directions n (N, 3): (N, 26).

        Root columns for every point, finger columns only along each point's own chain (at most
        4 joints), using n . (a x l) = l . (n x a): no (N, 3, 26) array is formed."""
        N = len(x)
        J = np.zeros((N, NUM_DOF))
        J[:, :3] = n @ st.dof_axis[:3].T
        J[:, 3:6] = np.cross(x - st.dof_anchor[3], n)
        cols = self._chain_cols[body]  # (N, L), -1 = padding
        ok = cols >= 0
        c = np.where(ok, cols, 0)
        lever = x[:, None, :] - st.dof_anchor[c]
        val = np.einsum("nlc,nlc->nl", lever, np.cross(n[:, None, :], st.dof_axis[c]))
        rows = np.broadcast_to(np.arange(N)[:, None], c.shape)
        J[rows[ok], c[ok]] = val[ok]
        return J

    @staticmethod
    def apply_step(pose: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """Pose after a Gauss-Newton step (world-frame root rotation increment composed on the left)."""
        q = pose + delta
        R = rotvec_to_mat(delta[3:6]) @ rotvec_to_mat(pose[3:6])
        rv = mat_to_rotvec(R)
        n = np.linalg.norm(rv)
        if n > ROOT_ROT_LIMIT:  # same rotation, other side of the pi wrap: stays inside the joint range
            rv = rv * (1.0 - 2.0 * np.pi / n)
        q[3:6] = rv
        return q

    # -------------------------------------------------------------------------------- distances
    def signed_distance(
        self, st: HandState, x: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Signed distance of world points x (N, 3) to the hand surface (negative inside).

        Returns (d (N,), prim (N,) index of the nearest primitive (capsules, then the palm box),
        s (N, 3) nearest surface point, normal (N, 3) outward unit normal at s)."""
        a, b, r = st.cap_a, st.cap_b, self.cap_radius
        ab = b - a
        t = np.clip(((x @ ab.T) - np.einsum("kc,kc->k", a, ab)) / np.einsum("kc,kc->k", ab, ab), 0.0, 1.0)
        c = a[None] + t[..., None] * ab[None]  # (N, C, 3) nearest axis points
        v = x[:, None] - c
        dist = np.sqrt(np.einsum("nkc,nkc->nk", v, v))
        d_cap = dist - r
        d_box, s_box, n_box = self._box_distance(st, x)
        k = np.argmin(d_cap, axis=1)
        idx = np.arange(len(x))
        d = d_cap[idx, k]
        n = v[idx, k] / np.maximum(dist[idx, k], 1e-9)[:, None]
        s = c[idx, k] + n * r[k][:, None]
        box = d_box < d
        if box.any():
            d[box], s[box], n[box] = d_box[box], s_box[box], n_box[box]
            k[box] = self.num_capsules
        return d, k, s, n

    def _box_distance(self, st: HandState, x: np.ndarray):
        """Signed distance (N,), nearest surface point (N, 3) and outward normal (N, 3) of the palm box."""
        xl = (x - st.box_c) @ st.box_R
        h = self.box_half
        q = np.abs(xl) - h
        d = np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)
        cl = np.clip(xl, -h, h)
        nl = xl - cl
        ins = d < 0
        if ins.any():  # inside: the nearest face
            f = np.argmax(q[ins], axis=-1)
            rows = np.flatnonzero(ins)
            sign = np.sign(xl[rows, f])
            cl[rows, f] = sign * h[f]
            nl[rows] = 0.0
            nl[rows, f] = sign
        nl /= np.maximum(np.linalg.norm(nl, axis=-1, keepdims=True), 1e-12)
        return d, cl @ st.box_R.T + st.box_c, nl @ st.box_R.T

    def surface_samples(self, st: HandState, per_capsule: int = 3, palm_grid: int = 3):
        """Sample points of the model for the free-space term: points on each capsule's axis and
        a grid over the palm's mid-plane; returns (centres (M, 3), radii (M,), body (M,))."""
        t = (np.arange(per_capsule) + 0.5) / per_capsule
        cen = st.cap_a[:, None] + t[None, :, None] * (st.cap_b - st.cap_a)[:, None]
        rad = np.repeat(self.cap_radius, per_capsule)
        body = np.repeat(self.cap_body, per_capsule)
        g = (np.arange(palm_grid) + 0.5) / palm_grid * 2 - 1
        gx, gy = np.meshgrid(g, g)
        loc = np.stack([gx.ravel() * self.box_half[0], gy.ravel() * self.box_half[1], 0 * gx.ravel()], 1)
        pc = st.box_c + loc @ st.box_R.T
        return (
            np.concatenate([cen.reshape(-1, 3), pc]),
            np.r_[rad, np.full(len(pc), self.box_half[2])],
            np.r_[body, np.full(len(pc), self.box_body)],
        )
