"""The 26-DoF physical hand (Sec. 4.1): MJCF data in ``hand.xml`` beside this file, numpy forward kinematics.

Pose vector (26,), the project's ``q``: root translation (3, m, world) + root rotation vector
(3, rad, world-from-hand axis-angle) + per finger (index, middle, ring, little, thumb)
MCP abduction, MCP flexion, PIP, DIP (rad). MuJoCo's qpos (27,) differs only in the root rotation,
stored there as the ball joint's quaternion; ``pose_to_qpos`` / ``qpos_to_pose`` convert.

``HandKinematics`` reads the kinematic tree from the compiled model once and then evaluates
body frames, capsule end points and fingertip sites for any batch of poses with array math,
which the tracker uses for thousands of hypotheses per frame (Sec. 4.1: kinematic estimator).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from hoic import geometry

HAND_XML = Path(__file__).with_name("hand.xml")
FINGERS = ("index", "middle", "ring", "little", "thumb")
FINGER_JOINTS = ("mcp_abd", "mcp_flex", "pip", "dip")
ROOT_DOFS = ("root_x", "root_y", "root_z", "root_rot_x", "root_rot_y", "root_rot_z")
DOF_NAMES = ROOT_DOFS + tuple(f"{f}_{j}" for f in FINGERS for j in FINGER_JOINTS)
FINGERTIP_SITES = tuple(f"{f}_tip" for f in FINGERS)
NUM_DOF = 26
ROOT_ROT_LIMIT = 3.0  # rad: the ball joint's range in hand.xml; keeps clear of the pi wrap point


@lru_cache(maxsize=1)
def load_hand_model() -> mujoco.MjModel:
    """The compiled hand alone (cached; treat it as read-only)."""
    return mujoco.MjModel.from_xml_path(str(HAND_XML))


def hand_spec() -> mujoco.MjSpec:
    """A fresh editable spec of the hand, for composing scenes (hand + object + table)."""
    return mujoco.MjSpec.from_file(str(HAND_XML))


def pose_to_qpos(pose: np.ndarray) -> np.ndarray:
    """(..., 26) pose -> (..., 27) MuJoCo qpos of the hand."""
    pose = np.asarray(pose, float)
    quat = geometry.rotvec_to_quat(pose[..., 3:6])
    return np.concatenate([pose[..., :3], quat, pose[..., 6:]], axis=-1)


def qpos_to_pose(qpos: np.ndarray) -> np.ndarray:
    """(..., 27) MuJoCo qpos of the hand -> (..., 26) pose."""
    qpos = np.asarray(qpos, float)
    rv = geometry.quat_to_rotvec(qpos[..., 3:7])
    return np.concatenate([qpos[..., :3], rv, qpos[..., 7:]], axis=-1)


def joint_ranges() -> np.ndarray:
    """(26, 2) lower/upper bound per pose entry: root translation unbounded, root rotation
    components within +-ROOT_ROT_LIMIT, finger joints from hand.xml."""
    m = load_hand_model()
    rng = np.empty((NUM_DOF, 2))
    rng[:3] = [-np.inf, np.inf]
    rng[3:6] = [-ROOT_ROT_LIMIT, ROOT_ROT_LIMIT]
    for i, name in enumerate(DOF_NAMES[6:], start=6):
        rng[i] = m.jnt_range[m.joint(name).id]
    return rng


def clip_to_ranges(pose: np.ndarray) -> np.ndarray:
    """Clamp finger angles into their joint ranges and the root rotation norm to its limit."""
    pose = np.array(pose, dtype=float, copy=True)
    rng = joint_ranges()
    pose[..., 6:] = np.clip(pose[..., 6:], rng[6:, 0], rng[6:, 1])
    rv = pose[..., 3:6]
    n = np.linalg.norm(rv, axis=-1, keepdims=True)
    pose[..., 3:6] = np.where(n > ROOT_ROT_LIMIT, rv * ROOT_ROT_LIMIT / np.maximum(n, 1e-12), rv)
    return pose


def hand_bodies(m: mujoco.MjModel) -> list[int]:
    """Body ids of the hand in a model (the palm and its descendants), in MuJoCo's topological order."""
    palm = m.body("palm").id
    out = []
    for b in range(m.nbody):
        a = b
        while a > 0 and a != palm:
            a = int(m.body_parentid[a])
        if a == palm:
            out.append(b)
    return out


def collision_primitives(m: mujoco.MjModel, local: dict[int, int]) -> tuple[list, list]:
    """The collision geometry of the bodies in ``local`` (MuJoCo body id -> index): capsules as
    (index, local end point a, local end point b, radius) and boxes as (index, local centre, local
    rotation, half sizes)."""
    caps, boxes = [], []
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        if b not in local:
            continue
        R = geometry.quat_to_mat(m.geom_quat[g])
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            half = R[:, 2] * m.geom_size[g, 1]
            caps.append((local[b], m.geom_pos[g] - half, m.geom_pos[g] + half, m.geom_size[g, 0]))
        elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            boxes.append((local[b], m.geom_pos[g].copy(), R, m.geom_size[g].copy()))
    return caps, boxes


@dataclass(frozen=True)
class FKResult:
    """Forward kinematics of a batch of poses. Shapes: body_pos (..., B, 3), body_rot (..., B, 3, 3),
    tip_pos (..., 5, 3) in metres, world frame. Body order = ``HandKinematics.body_names``."""

    body_pos: np.ndarray
    body_rot: np.ndarray
    tip_pos: np.ndarray


class HandKinematics:
    """Batched numpy forward kinematics that reproduces MuJoCo's ``mj_kinematics`` for the hand.

    Each body: frame = parent frame * (body_pos, body_quat), then its joints in order (slides
    translate along the current body axes, hinges rotate about their axis through ``jnt_pos``,
    the ball joint applies its rotation vector), exactly the composition MuJoCo performs.
    """

    def __init__(self, model: mujoco.MjModel | None = None):
        m = model if model is not None else load_hand_model()
        ids = hand_bodies(m)
        self.body_ids = np.array(ids)
        self.body_names = tuple(m.body(b).name for b in ids)
        local = {b: i for i, b in enumerate(ids)}
        self._parent = [local.get(int(m.body_parentid[b]), -1) for b in ids]
        self._body_pos = [m.body_pos[b].copy() for b in ids]
        self._body_rot = [geometry.quat_to_mat(m.body_quat[b]) for b in ids]
        dof_index = {n: i for i, n in enumerate(DOF_NAMES)}
        self._joints: list[list[tuple[str, np.ndarray, np.ndarray, int]]] = []
        for b in ids:
            js = []
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                name = m.joint(j).name
                kind = {mujoco.mjtJoint.mjJNT_SLIDE: "slide", mujoco.mjtJoint.mjJNT_HINGE: "hinge",
                        mujoco.mjtJoint.mjJNT_BALL: "ball"}[int(m.jnt_type[j])]
                col = dof_index["root_rot_x"] if kind == "ball" else dof_index[name]
                js.append((kind, m.jnt_axis[j].copy(), m.jnt_pos[j].copy(), col))
            self._joints.append(js)
        # every rotating joint's rotation comes from one batched Rodrigues call per forward pass
        self._hinge_cols = np.array([c for js in self._joints for k, _, _, c in js if k == "hinge"])
        self._hinge_axes = np.array([a for js in self._joints for k, a, _, _ in js if k == "hinge"])
        self._ball_col = next(c for js in self._joints for k, _, _, c in js if k == "ball")
        self.tip_body = np.array([local[int(m.site_bodyid[m.site(s).id])] for s in FINGERTIP_SITES])
        self.tip_local = np.stack([m.site_pos[m.site(s).id] for s in FINGERTIP_SITES])
        # Collision capsules: (body index, local end points, radius); the palm boxes separately.
        caps, boxes = collision_primitives(m, local)
        self.capsule_body = np.array([c[0] for c in caps])
        self.capsule_a = np.stack([c[1] for c in caps])
        self.capsule_b = np.stack([c[2] for c in caps])
        self.capsule_radius = np.array([c[3] for c in caps])
        self.box_body = np.array([b[0] for b in boxes])
        self.box_pos = np.stack([b[1] for b in boxes])
        self.box_rot = np.stack([b[2] for b in boxes])
        self.box_half = np.stack([b[3] for b in boxes])


    def forward(self, pose: np.ndarray) -> FKResult:
        """Body frames and fingertips for poses (..., 26)."""
        pose = np.asarray(pose, float)
        lead = pose.shape[:-1]
        P, R = [], []
        rv = np.concatenate([pose[..., self._hinge_cols, None] * self._hinge_axes,
                             pose[..., None, self._ball_col : self._ball_col + 3]], axis=-2)
        Rjs = geometry.rotvec_to_mat(rv)  # (..., hinges + 1, 3, 3): hinges in order, then the ball
        hinge = 0
        for i, js in enumerate(self._joints):
            p_par = np.zeros(lead + (3,)) if self._parent[i] < 0 else P[self._parent[i]]
            R_par = np.broadcast_to(np.eye(3), lead + (3, 3)) if self._parent[i] < 0 else R[self._parent[i]]
            p = p_par + R_par @ self._body_pos[i]
            Rb = R_par @ self._body_rot[i]
            for kind, axis, jpos, col in js:
                if kind == "slide":
                    p = p + (Rb @ axis) * pose[..., col, None]
                    continue
                if kind == "hinge":
                    Rj = Rjs[..., hinge, :, :]
                    hinge += 1
                else:
                    Rj = Rjs[..., -1, :, :]
                anchor = p + Rb @ jpos
                Rb = Rb @ Rj
                p = anchor - Rb @ jpos
            P.append(p)
            R.append(Rb)
        body_pos = np.stack(P, axis=-2)
        body_rot = np.stack(R, axis=-3)
        tip = body_pos[..., self.tip_body, :] + np.einsum(
            "...kij,kj->...ki", body_rot[..., self.tip_body, :, :], self.tip_local
        )
        return FKResult(body_pos, body_rot, tip)

    def capsules_world(self, fk: FKResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World end points (..., C, 3) x2 and radii (C,) of the collision capsules."""
        Rb = fk.body_rot[..., self.capsule_body, :, :]
        pb = fk.body_pos[..., self.capsule_body, :]
        a = pb + np.einsum("...kij,kj->...ki", Rb, self.capsule_a)
        b = pb + np.einsum("...kij,kj->...ki", Rb, self.capsule_b)
        return a, b, self.capsule_radius


@lru_cache(maxsize=1)
def kinematics() -> HandKinematics:
    """The hand's numpy forward kinematics, built once (treat it as read-only)."""
    return HandKinematics()
