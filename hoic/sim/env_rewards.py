"""Reward wiring of the imitation env: the one place that turns simulator arrays into the inputs
of the pure reward and contact-model functions (``hoic.sim.rewards``, ``hoic.sim.contact_model``).

Per policy step, from the batched ``SimFrame`` (world frame everywhere):

* mimic inputs: simulated vs reference finger angles, 20 hand points, 16 bone rotations, hand
  velocity (root linear and world angular velocity, finger rates), object pose and velocity;
* physics inputs: every object contact (hand and table) with its normal into the object, the
  object's velocity relative to the touching body at each point, the centre of mass, mass,
  world inertia R I R^T, the COM acceleration and angular acceleration from velocity
  differences over the policy step, the world angular velocity (MuJoCo's cvel, never Euler
  rates), gravity from the model, one mu (the simulator's), the compensation wrench.

r = r_mimic * r_phys (Sec. 3.1); every term goes to ``terms`` under its config name.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hoic import geometry
from hoic.sim import contact_model as cm
from hoic.sim.batch import SimFrame
from hoic.sim.scene import HAND, OBJECT, SceneIndex


def simulator_mu(model: mujoco.MjModel, index: SceneIndex) -> float:
    """The sliding friction MuJoCo uses for hand-object contacts (the max of the two geoms')."""
    obj = model.geom_friction[index.geom_class == OBJECT, 0]
    hnd = model.geom_friction[index.geom_class == HAND, 0]
    return float(max(obj.max(initial=0.0), hnd.max(initial=0.0)))


class RewardWiring:
    """Holds the reward / contact-model configuration and computes r_t for a batch."""

    def __init__(self, model: mujoco.MjModel, index: SceneIndex, rewards: dict, contact_model: dict):
        self.index = index
        self.mu = simulator_mu(model, index)
        self.gravity = model.opt.gravity.copy()
        self.reward_cfg = dict(rewards)
        self.cm_cfg = dict(contact_model)
        self.cm_cfg.pop("mu", None)  # one mu: the simulator's

    def physics_inputs(
        self, fr: SimFrame, lin_acc: np.ndarray, ang_acc: np.ndarray, wrench: np.ndarray, valid: np.ndarray
    ) -> dict:
        """Arrays for ``contact_model.surface_contact_model_batch`` (envs with ``valid`` False
        are passed with no contacts and zero motion so that a diverged env cannot raise)."""
        E = len(fr.qpos)
        ok = valid[:, None] & fr.contact_valid
        e_idx, k_idx = np.nonzero(ok)
        points = fr.contact_pos[e_idx, k_idx]
        v_other, w_other = fr.contact_other_velocity()
        v_obj = fr.object_point_velocity(fr.contact_pos)
        rel_vel = (v_obj - v_other)[e_idx, k_idx]
        rel_w = (fr.object_cvel[:, None, :3] - w_other)[e_idx, k_idx]
        R = fr.object_rot
        zero = ~valid[:, None]
        com = np.where(zero, 0.0, fr.object_com)
        inertia = np.einsum(
            "eij,jk,elk->eil",
            np.where(zero[..., None], np.eye(3), R),
            self.index.inertia_local,
            np.where(zero[..., None], np.eye(3), R),
        )
        return dict(
            contact_env=e_idx,
            points=points,
            normals=fr.contact_normal[e_idx, k_idx],
            com=com,
            mass=np.full(E, self.index.mass),
            inertia=inertia,
            lin_acc=np.where(zero, 0.0, lin_acc),
            ang_vel=np.where(zero, 0.0, fr.object_angvel),
            ang_acc=np.where(zero, 0.0, ang_acc),
            gravity=self.gravity,
            mu=self.mu,
            rel_vel=rel_vel,
            rel_ang_vel=rel_w,
            is_support=fr.contact_support[e_idx, k_idx],
            compensation_force=np.where(zero, 0.0, wrench[:, :3]),
            compensation_torque=np.where(zero, 0.0, wrench[:, 3:]),
        )

    def compute(
        self,
        fr: SimFrame,
        env,
        target: np.ndarray,
        lin_acc: np.ndarray,
        ang_acc: np.ndarray,
        wrench: np.ndarray,
        diverged: np.ndarray,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reward (E,) and its terms for the state ``fr`` against reference frames ``target``."""
        valid = ~diverged
        phys = cm.surface_contact_model_batch(
            **self.physics_inputs(fr, lin_acc, ang_acc, wrench, valid), **self.cm_cfg
        )
        f_res = np.linalg.norm(phys.f_res, axis=1)
        tau_res = np.linalg.norm(phys.tau_res, axis=1)
        terms = _provisional_rewards(fr, env, target, f_res, tau_res)
        terms["residual_force"] = f_res
        terms["residual_torque"] = tau_res
        terms["compensation_force"] = np.linalg.norm(wrench[:, :3], axis=1)
        terms["compensation_torque"] = np.linalg.norm(wrench[:, 3:], axis=1)
        terms["num_contacts"] = fr.contact_valid.sum(axis=1).astype(float)
        reward = terms["mimic"] * terms["phys"]
        terms["reward"] = reward
        return reward, terms


def _provisional_rewards(fr: SimFrame, env, t: np.ndarray, f_res, tau_res) -> dict[str, np.ndarray]:
    """Stand-in for hoic.sim.rewards until it lands (same equations, METHOD.md constants)."""
    ref = env.ref
    e_pose = np.linalg.norm(fr.qpos[:, 7:27] - ref.hand_pose[t, 6:], axis=1)
    pts = np.concatenate([fr.body_pos[:, 1:], fr.tip_pos], axis=1)
    e_joint = np.linalg.norm((pts - env.ref_points[t]).reshape(len(t), -1), axis=1)
    e_orient = geometry.rot_angle_between(fr.body_rot, env.ref_body_rot[t]).sum(axis=1)
    hv = np.concatenate([fr.qvel[:, :3], fr.body_cvel[:, 0, :3], fr.qvel[:, 6:26]], axis=1)
    e_vel = np.linalg.norm(hv - ref.hand_vel[t], axis=1)
    e_opos = np.linalg.norm(fr.object_pos - ref.object_pose[t, :3], axis=1)
    e_orot = geometry.rot_angle_between(fr.object_rot, env.ref_object_rot[t])
    ov = np.concatenate([fr.object_linvel, fr.object_angvel], axis=1)
    e_ovel = np.linalg.norm(ov - ref.object_vel[t], axis=1)
    r = {
        "pose": np.exp(-1.3 * e_pose),
        "joint": np.exp(-2.7 * e_joint),
        "orient": np.exp(-1.0 * e_orient),
        "vel": np.exp(-0.05 * e_vel),
        "opos": np.exp(-10.0 * e_opos),
        "orot": np.exp(-1.0 * e_orot),
        "ovel": np.exp(-0.05 * e_ovel),
    }
    r["hand"] = 0.25 * r["pose"] + 0.45 * r["joint"] + 0.2 * r["orient"] + 0.1 * r["vel"]
    r["object"] = (0.2 * r["opos"] + 0.4 * r["orot"] + 0.1 * r["ovel"]) / 0.7
    r["mimic"] = r["hand"] * r["object"]
    r["phys"] = np.exp(-0.1 * (f_res + tau_res))
    return r
