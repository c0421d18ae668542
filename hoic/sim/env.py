"""The imitation environment of Sec. 3.1: a batch of MuJoCo hands imitating reference clips, with
the compensation wrench on the object, r = r_mimic * r_phys, random start and early termination.

``ImitationEnv`` is the batched numpy core (E envs of one scene). Its time index is a reference
frame: an env at frame t holds the simulated state that imitates frame t; ``step`` drives it
towards frame t+1 (PD targets = reference t+1 + residual, the compensation wrench held for the
15 substeps), then rewards and terminations compare the new state with reference t+1, and the
observation shows frames t+2..t+N+1. PD target and reward read the same frame.

Adapters for learners: ``hoic.sim.vec_env.HOIVecEnv`` (rsl-rl) and ``hoic.sim.vec_env.HOIGymEnv``
(gymnasium, one env). The refine stage drives the core directly::

    env = ImitationEnv(Reference.from_motion(...), num_envs=1, terminate=False, **cfg["env"], ...)
    env.reset_to([0], [first_frame]); obs = env.observe()
    while not done: result = env.step(policy(obs)); obs = env.observe(); env.frame, result.terms ...
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hoic import config, geometry, hand
from hoic.learn.dataset import Reference
from hoic.sim import env_rewards
from hoic.sim import object_controller as oc
from hoic.sim import observation as obs_mod
from hoic.sim.batch import BatchSim, SimFrame
from hoic.sim.scene import SceneIndex, build_scene


def resolve_qp_device(qp_device: str, backend: str) -> str:
    """``env.qp_device`` -> "host" or a torch device (see ``ImitationEnv``)."""
    if qp_device != "auto":
        return qp_device
    if backend == "warp":
        import torch

        if torch.cuda.is_available():
            return "cuda:0"
    return "host"


# the reference states' sensor data (``ImitationEnv._reference_sensors``) is kept up to this size
_SENSOR_CACHE_BYTES = 512 * 2**20


@dataclass
class StepResult:
    """What one policy step gives (E envs).

    reward (E,); terminated (E,) bool: early termination (deviation or a diverging simulation);
    truncated (E,) bool: time-out (end of clip or max episode length), never set together with
    terminated; diverged (E,) bool: the simulation blew up (NaN, bad qacc, huge velocity) and
    that env's state is invalid until reset; terms: name -> (E,) every reward term and
    diagnostic (``hoic.sim.env_rewards``); wrench (E, 6): the compensation force (N) and torque
    (N m) applied, world frame; residual (E, 6): the contact model's residual force and torque
    (what the hand and table contacts could not explain)."""

    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    diverged: np.ndarray
    terms: dict[str, np.ndarray]
    wrench: np.ndarray
    residual: np.ndarray


class ImitationEnv:
    """Batched imitation env over a ``Reference``.

    Args (the ``env`` section of config.yaml unless noted):
        reference: the clips to imitate (``hoic.learn.dataset``).
        num_envs: parallel simulations.
        seed: seed of the random starts.
        future_frames: N of Eq. 2.
        root_rotation: "gravity" | "world_6d" (``hoic.sim.observation``).
        compensation: False = the "no compensation" ablation (26-D action).
        max_episode_steps: time-out length in policy steps.
        max_contacts: object contacts kept per env.
        num_threads: stepping threads, 0 = one per core.
        stepper: "rollout" | "threads" (``hoic.sim.batch.BatchSim``).
        max_qvel: |qvel| beyond this (m/s, rad/s) counts as a diverging simulation.
        action: residual / wrench scales (config ``env.action``; missing keys: the schema's defaults).
        termination: deviation thresholds (config ``env.termination``, defaults as ``action``):
            object position (m), object rotation (rad), mean hand joint position (m).
        terminate: False disables early termination on deviation (refinement).
        rewards / contact_model: config sections of ``hoic.sim.rewards`` /
            ``hoic.sim.contact_model`` (None = the configuration's defaults).
        pd_lead: the PD targets lead the reference by each actuator's kv / kp along its velocity
            (``hoic.sim.observation.action_to_control``), so that the zero action follows a
            moving reference instead of lagging 0.1 s behind it.
        pd_interpolate: the PD targets move linearly from the last policy step's to the new ones
            over the substeps (``hoic.sim.batch.BatchSim``) instead of jumping once per step.
        backend: "mujoco" (the C engine, ``stepper``) | "warp" (MuJoCo Warp, ``hoic.sim.warp_backend``)
            on ``warp_device`` ("auto": the first CUDA device, else the CPU).
        qp_device: where the contact-model QP is solved: "host" (the compiled solver, one env
            after another), a torch device ("cuda:0", "cpu": ``hoic.sim.qp_torch``, batched over
            the envs), "auto" = cuda:0 with the warp backend on a machine with a GPU, else host.
        object_controller: the base object controller (``hoic.sim.object_controller``) that the
            compensation is a residual on; its gain scale follows ``progress`` (the training
            adapter sets it, 0..1), None = after training: the schedule's floor.
    """

    def __init__(
        self,
        reference: Reference,
        num_envs: int = 64,
        seed: int = 0,
        *,
        future_frames: int = 5,
        root_rotation: str = "gravity",
        compensation: bool = True,
        max_episode_steps: int = 300,
        max_contacts: int = 32,
        num_threads: int = 0,
        stepper: str = "rollout",
        max_qvel: float = 200.0,
        action: dict | None = None,
        termination: dict | None = None,
        terminate: bool = True,
        rewards: dict | None = None,
        contact_model: dict | None = None,
        object_controller: dict | None = None,
        pd_lead: bool = True,
        pd_interpolate: bool = True,
        backend: str = "mujoco",
        warp_device: str = "auto",
        qp_device: str = "auto",
    ):
        self.ref = reference
        self.num_envs = num_envs
        self.future_frames = future_frames
        self.root_rotation = root_rotation
        self.compensation = compensation
        self.max_episode_steps = max_episode_steps
        self.max_qvel = max_qvel
        self.terminate_on_deviation = terminate
        self.action_scales = config.with_defaults("env.action", action)  # defaults: the schema's
        self.thresholds = config.with_defaults("env.termination", termination)
        self.rng = np.random.default_rng(seed)
        self.controller = oc.settings(object_controller)
        self.progress: float | None = None  # training progress 0..1 (HOIVecEnv), None = refinement

        self.model = build_scene(reference.object_xml, reference.table_height)
        self.index = SceneIndex.from_model(self.model, reference.fps)
        if backend not in ("mujoco", "warp"):
            raise ValueError(f"env.backend must be 'mujoco' or 'warp', got {backend!r}")
        physics = build_scene(reference.object_xml, reference.table_height, readout=False)
        self.sim = BatchSim(
            self.model,
            self.index,
            num_envs,
            max_contacts,
            num_threads,
            "warp" if backend == "warp" else stepper,
            pd_interpolate,
            physics,
            None if warp_device == "auto" else warp_device,
        )
        m = self.model  # position actuators: gain kp = gainprm[0], bias -kv = biasprm[2]
        kv = -m.actuator_biasprm[:26, 2]
        self.pd_lead = kv / m.actuator_gainprm[:26, 0] if pd_lead else None
        # the root slides carry the whole hand: its inertia lags a servo by M a / kp as well
        self._root_mass_over_kv = float(m.body_subtreemass[self.index.palm_body]) / kv[:3]
        self.dt = 1.0 / reference.fps
        self.gravity = self.model.opt.gravity.copy()
        # None: the configuration's defaults
        rewards = config.section_defaults("rewards") if rewards is None else rewards
        contact_model = config.section_defaults("contact_model") if contact_model is None else contact_model
        self.rewards = env_rewards.RewardWiring(
            self.model, self.index, rewards, contact_model, resolve_qp_device(qp_device, backend)
        )
        self._precompute_reference()

        self.obs_dim = obs_mod.observation_size(future_frames, root_rotation)
        self.num_actions = obs_mod.action_size(compensation)
        self.frame_idx = np.zeros(num_envs, np.int64)
        self.episode_length = np.zeros(num_envs, np.int64)
        self.wrench = np.zeros((num_envs, 6))
        self.reset()

    # ---------------------------------------------------------------------------- reference
    def _precompute_reference(self) -> None:
        r = self.ref
        fk = hand.kinematics().forward(r.hand_pose)
        self.ref_body_pos = fk.body_pos  # (F, 16, 3)
        self.ref_body_rot = fk.body_rot
        self.ref_tip_pos = fk.tip_pos
        self.ref_points = np.concatenate([fk.body_pos[:, 1:], fk.tip_pos], axis=1)  # (F, 20, 3)
        self.ref_root_rot = fk.body_rot[:, 0]
        self.ref_object_rot = obs_mod.quat_to_mat(r.object_pose[:, 3:7])
        self.ref_qpos = np.concatenate([hand.pose_to_qpos(r.hand_pose), r.object_pose], axis=1)
        # MuJoCo qvel: ball joint and free joint angular velocities live in the body frame
        qv = np.zeros((r.num_frames, 32))
        qv[:, :3] = r.hand_vel[:, :3]
        qv[:, 3:6] = np.einsum("fji,fj->fi", self.ref_root_rot, r.hand_vel[:, 3:6])
        qv[:, 6:26] = r.hand_vel[:, 6:]
        qv[:, 26:29] = r.object_vel[:, :3]
        qv[:, 29:32] = np.einsum("fji,fj->fi", self.ref_object_rot, r.object_vel[:, 3:])
        self.ref_qvel = qv
        self._sensed = None  # sensor data of the reference states (``_reference_sensors``)
        # the velocity the PD targets lead along (pd_lead): the root's includes its acceleration,
        # so that lead * v_lead = kv/kp v + M/kp a (damping and inertia of the root servo)
        self.ref_lead_vel = r.hand_vel.copy()
        # (backward differences: the streaming window ends one frame after the step's target)
        self.ref_lead_vel[:, :3] += self._root_mass_over_kv * oc.clip_gradient(
            r.hand_vel[:, :3], r.clip_start, r.clip_length, 1.0 / r.fps, backward=True
        )
        # base object controller targets: the reference centre of mass and its derivatives
        dt = 1.0 / r.fps
        self.ref_com = r.object_pose[:, :3] + self.ref_object_rot @ self.index.com_local
        self.ref_com_vel = oc.clip_gradient(self.ref_com, r.clip_start, r.clip_length, dt)
        self.ref_com_acc = oc.clip_gradient(self.ref_com_vel, r.clip_start, r.clip_length, dt)
        self.ref_ang_acc = oc.clip_gradient(r.object_vel[:, 3:], r.clip_start, r.clip_length, dt)
        rng = hand.joint_ranges()
        self.finger_half_range = 0.5 * (rng[6:, 1] - rng[6:, 0])
        # frames a random start may pick: any frame with a successor in its clip
        self.start_frames = np.flatnonzero(np.arange(r.num_frames) < r.clip_end)
        if self.start_frames.size == 0:
            raise ValueError("reference has no clip of two or more frames")

    def set_reference(self, reference: Reference) -> None:
        """Swap the reference clips (same object model and table: the scene is kept), e.g. a
        streaming window; the simulated states and frame indices are left as they are."""
        if (reference.object_xml, reference.table_height, reference.fps) != (
            self.ref.object_xml,
            self.ref.table_height,
            self.ref.fps,
        ):
            raise ValueError("set_reference: a reference for another object model, table or fps")
        self.ref = reference
        self._precompute_reference()

    def future_index(self, frames: np.ndarray, offset: int = 1) -> np.ndarray:
        """(E, N) reference frames frames+offset .. frames+offset+N-1, held at the clip end."""
        f = frames[:, None] + offset + np.arange(self.future_frames)[None]
        return np.minimum(f, self.ref.clip_end[frames][:, None])

    # --------------------------------------------------------------------------------- reset
    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Random start (DeepMimic RSI): each env starts at a uniformly drawn reference frame."""
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids, np.int64)
        if ids.size:
            self.reset_to(ids, self.rng.choice(self.start_frames, size=ids.size))

    def reset_to(self, env_ids, frames) -> None:
        """Put envs ``env_ids`` into the reference state (pose and velocity) of ``frames``."""
        ids = np.asarray(env_ids, np.int64)
        f = np.asarray(frames, np.int64)
        self.sim.set_state(ids, self.ref_qpos[f], self.ref_qvel[f], self._reference_sensors(f))
        self.frame_idx[ids] = f
        self.episode_length[ids] = 0
        self.wrench[ids] = 0.0

    def _reference_sensors(self, frames: np.ndarray):
        """``BatchSim.sense`` of the reference states at ``frames``, read for every frame of the
        reference at the first reset (one read-out step of them all in MuJoCo's threads), so that
        a random start costs no read-out step of its own; None where the stepper does not take it,
        or where the reference is too long to keep its sensor data."""
        if self.sim.stepper != "rollout":
            return None
        if self._sensed is None:
            m = self.model
            if self.ref.num_frames * (m.nsensordata + 1 + m.nq + m.nv) * 8 > _SENSOR_CACHE_BYTES:
                return None
            self._sensed = self.sim.sense(self.ref_qpos, self.ref_qvel)
        return tuple(x[frames] for x in self._sensed)

    # ---------------------------------------------------------------------------------- step
    def step(self, actions: np.ndarray) -> StepResult:
        """Apply actions (E, num_actions) for one policy step (no automatic reset)."""
        fr = self.sim.frame
        target = np.minimum(self.frame_idx + 1, self.ref.clip_end[self.frame_idx])
        ctrl, wrench, _ = obs_mod.action_to_control(
            np.asarray(actions, float),
            self.ref.hand_pose[target],
            fr.body_rot[:, 0],
            self.finger_half_range,
            self.action_scales["root_position"],
            self.action_scales["root_rotation"],
            self.action_scales["finger"],
            self.action_scales["force"],
            self.action_scales["torque"],
            self.compensation,
            ref_vel=self.ref_lead_vel[target],
            lead=self.pd_lead,
        )
        # the policy's compensation is a residual on the base object controller's wrench
        policy_wrench = wrench
        wrench = policy_wrench + self.base_wrench(self.frame_idx)
        prev_v, prev_w = fr.object_cvel[:, 3:].copy(), fr.object_cvel[:, :3].copy()
        updates = int(self.controller["updates_per_step"]) if self.controller_scale() > 0.0 else 1
        if updates > 1:
            frames, oq, ov = self.frame_idx, self.index.object_qpos, self.index.object_qvel

            def update(j, qpos, qvel):
                state = oc.free_body_state(qpos[:, oq : oq + 7], qvel[:, ov : ov + 6], self.index.com_local)
                return policy_wrench + self.base_wrench(frames, target, j / updates, state)

            self.sim.step(ctrl, wrench, update, updates)
            wrench = self.sim.wrench.copy()  # the mean applied over the step
        else:
            self.sim.step(ctrl, wrench)
        self.wrench[:] = wrench
        self.frame_idx = target
        self.episode_length += 1
        diverged = self._diverged(fr)
        # accelerations from velocity differences over the policy step (world frame);
        # a diverged env gets reward 0 (the contact model sees it with no contacts, at rest)
        lin_acc = (fr.object_cvel[:, 3:] - prev_v) / self.dt
        ang_acc = (fr.object_cvel[:, :3] - prev_w) / self.dt
        reward, terms = self.rewards.compute(fr, self, target, lin_acc, ang_acc, wrench, diverged)
        reward = np.where(diverged | np.isnan(reward), 0.0, reward)
        deviated = self._deviation(fr, target, terms)
        terminated = diverged | (deviated & self.terminate_on_deviation)
        truncated = ~terminated & (
            (target >= self.ref.clip_end[target]) | (self.episode_length >= self.max_episode_steps)
        )
        residual = self.rewards.residual.copy()
        return StepResult(reward, terminated, truncated, diverged, terms, wrench, residual)

    def controller_scale(self) -> float:
        """Gain scale of the base object controller now (``hoic.sim.object_controller.scale``)."""
        return oc.scale(self.progress, self.controller)

    def base_wrench(self, frames: np.ndarray, target=None, x: float = 0.0, state=None) -> np.ndarray:
        """(E, 6) base controller wrench towards the reference at ``frames`` (the frames the envs
        are at), or ``x`` of the way on to ``target``, from the simulated state (``state``:
        ``oc.free_body_state``'s tuple; None: the current frame's); its feed-forward is the
        reference's acceleration at ``frames``. Held over a policy step divided by
        ``updates_per_step``."""
        s = self.controller_scale()
        if s == 0.0:
            return np.zeros((self.num_envs, 6))
        if state is None:
            fr = self.sim.frame
            state = (fr.object_com, fr.object_cvel[:, 3:], fr.object_rot, fr.qpos[:, 30:34], fr.object_angvel)
        f = frames
        ref_com, ref_vel = self.ref_com[f], self.ref_com_vel[f]
        ref_quat, ref_w = self.ref.object_pose[f, 3:7], self.ref.object_vel[f, 3:]
        if x > 0.0:
            t = target
            ref_com = ref_com + x * (self.ref_com[t] - ref_com)
            ref_vel = ref_vel + x * (self.ref_com_vel[t] - ref_vel)
            ref_w = ref_w + x * (self.ref.object_vel[t, 3:] - ref_w)
            q1 = self.ref.object_pose[t, 3:7]
            q1 = np.where(np.einsum("ei,ei->e", q1, ref_quat)[:, None] < 0, -q1, q1)
            ref_quat = ref_quat + x * (q1 - ref_quat)  # normalised where it is used (any norm)
        c = self.controller
        com, com_vel, rot, quat, ang_vel = state
        return oc.base_wrench(
            com,
            com_vel,
            rot,
            quat,
            ang_vel,
            ref_com,
            ref_vel,
            self.ref_com_acc[f],
            ref_quat,
            ref_w,
            self.ref_ang_acc[f],
            self.index.mass,
            self.index.inertia_local,
            self.gravity,
            frequency_hz=c["frequency_hz"],
            damping_ratio=c["damping_ratio"],
            s=s,
            hold_s=self.dt / c["updates_per_step"] if c["sampled_gains"] else 0.0,
            max_feedback_g=c["max_feedback_g"],
        )

    def _diverged(self, fr: SimFrame) -> np.ndarray:
        finite = np.isfinite(fr.qpos).all(axis=1) & np.isfinite(fr.qvel).all(axis=1)
        big = ~(np.abs(fr.qvel) <= self.max_qvel).all(axis=1)  # NaN counts as big
        return fr.unstable | ~finite | big

    def _deviation(self, fr: SimFrame, target: np.ndarray, terms: dict) -> np.ndarray:
        """Early termination tests (Sec. 4.1) of the simulated state against the reference."""
        th = self.thresholds
        obj_pos_err = np.linalg.norm(fr.object_pos - self.ref.object_pose[target, :3], axis=1)
        obj_rot_err = geometry.rot_angle_between(fr.object_rot, self.ref_object_rot[target])
        points = np.concatenate([fr.body_pos[:, 1:], fr.tip_pos], axis=1)
        joint_err = np.linalg.norm(points - self.ref_points[target], axis=2).mean(axis=1)
        terms["object_position_error"] = obj_pos_err
        terms["object_rotation_error"] = obj_rot_err
        terms["hand_joint_error"] = joint_err
        bad = ~(np.isfinite(obj_pos_err) & np.isfinite(obj_rot_err) & np.isfinite(joint_err))
        return (
            bad
            | (obj_pos_err > th["object_position"])
            | (obj_rot_err > th["object_rotation"])
            | (joint_err > th["hand_joint"])
        )

    # --------------------------------------------------------------------------- observation
    def observe(self) -> np.ndarray:
        """State s_t (E, obs_dim) float32 of Eq. 2 for the current frame of every env."""
        fr = self.sim.frame
        fut = self.future_index(self.frame_idx)
        r = self.ref
        points = np.concatenate([fr.body_pos[:, 1:], fr.tip_pos], axis=1)
        obs = obs_mod.observation(
            root_pos=fr.body_pos[:, 0],
            root_rot=fr.body_rot[:, 0],
            finger_q=fr.qpos[:, 7:27],
            finger_qd=fr.qvel[:, 6:26],
            root_linvel=fr.qvel[:, :3],
            root_angvel=fr.body_vel[:, 0, :3],
            points=points,
            object_pos=fr.object_pos,
            object_rot=fr.object_rot,
            object_linvel=fr.object_linvel,
            object_angvel=fr.object_angvel,
            ref_finger_q=r.hand_pose[:, 6:],
            ref_root_pos=r.hand_pose[:, :3],
            ref_root_rot=self.ref_root_rot,
            ref_points=self.ref_points,
            ref_object_pos=r.object_pose[:, :3],
            ref_object_rot=self.ref_object_rot,
            root_rotation=self.root_rotation,
            frames=fut,
        )
        # a diverged env (reset by its owner before its next step) must not hand NaN to a network
        return np.where(np.isfinite(obs), obs, np.float32(0.0))

    # ------------------------------------------------------------------------------ read back
    @property
    def frame(self) -> SimFrame:
        """The batched simulator state (``hoic.sim.batch.SimFrame``)."""
        return self.sim.frame

    def hand_pose(self) -> np.ndarray:
        """(E, 26) simulated hand pose (CONTRIBUTING.md pose vector)."""
        return hand.qpos_to_pose(self.sim.frame.qpos[:, :27])

    def object_pose(self) -> np.ndarray:
        """(E, 7) simulated object pose (position + wxyz)."""
        q = self.sim.frame.qpos[:, 27:34].copy()
        q[:, 3:] /= np.linalg.norm(q[:, 3:], axis=1, keepdims=True)
        return q

    def contacts(self, env: int) -> dict[str, np.ndarray]:
        """Object contacts of one env: pos (k, 3), normal (k, 3) into the object, dist (k,),
        hand_body (k,) index into ``hand.HandKinematics().body_names`` (-1 = table)."""
        fr = self.sim.frame
        v = fr.contact_valid[env]
        hb = np.where(fr.contact_support[env][v], -1, fr.contact_hand_body[env][v])
        return {
            "pos": fr.contact_pos[env][v].copy(),
            "normal": fr.contact_normal[env][v].copy(),
            "dist": fr.contact_dist[env][v].copy(),
            "hand_body": hb,
        }

    def close(self) -> None:
        self.sim.close()
