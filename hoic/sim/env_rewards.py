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

r = r_mimic * r_phys (Sec. 3.1) by ``hoic.sim.rewards.reward_terms``; every term goes to ``terms``
under its config name, with the residual / compensation magnitudes and the contact count.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hoic import config
from hoic.sim import contact_model as cm
from hoic.sim import rewards as rw
from hoic.sim.batch import SimFrame
from hoic.sim.scene import HAND, OBJECT, SceneIndex


def simulator_mu(model: mujoco.MjModel, index: SceneIndex) -> float:
    """The sliding friction MuJoCo uses for hand-object contacts (the max of the two geoms')."""
    obj = model.geom_friction[index.geom_class == OBJECT, 0]
    hnd = model.geom_friction[index.geom_class == HAND, 0]
    return float(max(obj.max(initial=0.0), hnd.max(initial=0.0)))


class RewardWiring:
    """Holds the reward / contact-model configuration and computes r_t for a batch."""

    def __init__(
        self,
        model: mujoco.MjModel,
        index: SceneIndex,
        rewards: dict,
        contact_model: dict,
        qp_device: str = "host",
    ):
        self.index = index
        self.mu = simulator_mu(model, index)
        self.gravity = model.opt.gravity.copy()
        self.reward_cfg = rw.RewardConfig.from_section(**rewards)
        self.cm_cfg = config.with_defaults("contact_model", contact_model)
        self.qp_device = qp_device  # "host" (the compiled solver) or a torch device (hoic.sim.qp_torch)
        # PPO iteration for the reward curriculum (set by the learner's adapter)
        self.iteration = 0
        self.residual = np.zeros((0, 6))
        # the last step's contact-model solution (forces per extended point), for read-back
        self.contact_model_result: cm.BatchContactModelResult | None = None

    def physics_inputs(
        self, fr: SimFrame, lin_acc: np.ndarray, ang_acc: np.ndarray, wrench: np.ndarray, valid: np.ndarray
    ) -> dict:
        """Arrays for ``contact_model.surface_contact_model_batch`` (envs with ``valid`` False
        are passed with no contacts and zero motion so that a diverged env cannot raise)."""
        E = len(fr.qpos)
        ok = valid[:, None] & fr.contact_valid
        e_idx, k_idx = np.nonzero(ok)
        points = fr.contact_pos[e_idx, k_idx]
        rel_vel, rel_w = fr.contact_relative_velocity(e_idx, k_idx)
        R = fr.object_rot
        zero = ~valid[:, None]
        com = np.where(zero, 0.0, fr.object_com)
        R = np.where(zero[..., None], np.eye(3), R)
        inertia = R @ self.index.inertia_local @ np.swapaxes(R, -1, -2)  # world inertia R I R^T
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
        """Reward (E,) and its terms for the state ``fr`` against reference frames ``target``
        (``env``: the ``ImitationEnv`` holding the precomputed reference arrays)."""
        valid = ~diverged
        phys = cm.surface_contact_model_batch(
            **self.physics_inputs(fr, lin_acc, ang_acc, wrench, valid),
            **self.cm_cfg,
            qp_device=self.qp_device,
        )
        ks = rw.curriculum(self.iteration, self.reward_cfg)
        terms = rw.reward_terms(
            simulated_motion(fr), reference_motion(env, target), phys.f_res, phys.tau_res, ks, self.reward_cfg
        )
        terms["residual_force"] = np.linalg.norm(phys.f_res, axis=1)
        terms["residual_torque"] = np.linalg.norm(phys.tau_res, axis=1)
        terms["compensation_force"] = np.linalg.norm(wrench[:, :3], axis=1)
        terms["compensation_torque"] = np.linalg.norm(wrench[:, 3:], axis=1)
        terms["num_contacts"] = fr.contact_valid.sum(axis=1).astype(float)
        # the residual wrench itself (E, 6) for read-back (refinement, metrics)
        self.residual = np.concatenate([phys.f_res, phys.tau_res], axis=1)
        self.contact_model_result = phys
        return terms["reward"], terms


    def contact_forces(self, e: int, is_support: np.ndarray) -> np.ndarray:
        """The last step's net contact-model force (K, 3) at each simulated contact of env ``e``
        (``is_support`` (K,): its contacts in the simulator's order); zero at a contact the model
        left out (support contacts with ``contact_model.support_contacts`` false)."""
        is_support = np.asarray(is_support, bool)
        out = np.zeros((len(is_support), 3))
        phys = self.contact_model_result
        keep = ~is_support if not self.cm_cfg["support_contacts"] else np.ones(len(is_support), bool)
        mine = phys.point_env == e if phys is not None else np.zeros(0, bool)
        if mine.any() and keep.any():
            # extended points are contact-major (5 or 1 per kept contact, hoic.sim.contact_geometry)
            out[keep] = phys.forces[mine].reshape(int(keep.sum()), -1, 3).sum(axis=1)
        return out


def simulated_motion(fr: SimFrame) -> rw.MotionState:
    """The simulated side of the mimic reward (world frame, the dataset's velocity layout)."""
    q = fr.qpos[:, 30:34]
    return rw.MotionState(
        finger_angles=fr.qpos[:, 7:27],
        hand_points=np.concatenate([fr.body_pos[:, 1:], fr.tip_pos], axis=1),
        bone_rot=fr.body_rot,
        hand_vel=np.concatenate([fr.qvel[:, :3], fr.body_vel[:, 0, :3], fr.qvel[:, 6:26]], axis=1),
        object_pos=fr.object_pos,
        object_quat=q / np.linalg.norm(q, axis=1, keepdims=True),
        object_lin_vel=fr.object_linvel,
        object_ang_vel=fr.object_angvel,
    )


def reference_motion(env, t: np.ndarray) -> rw.MotionState:
    """The reference side at frames ``t`` (precomputed forward kinematics of the reference)."""
    ref = env.ref
    return rw.MotionState(
        finger_angles=ref.hand_pose[t, 6:],
        hand_points=env.ref_points[t],
        bone_rot=env.ref_body_rot[t],
        hand_vel=ref.hand_vel[t],
        object_pos=ref.object_pose[t, :3],
        object_quat=ref.object_pose[t, 3:7],
        object_lin_vel=ref.object_vel[t, :3],
        object_ang_vel=ref.object_vel[t, 3:],
    )
