"""Many MuJoCo instances of one scene stepped in parallel, with no Python per env inside a step.

One policy step = ``n_substeps`` physics steps (15 at 450 Hz / 30 Hz) with the PD targets in
``ctrl`` (held, or with ``interpolate`` moved linearly from the last step's targets to the new ones
across the substeps) and the compensation wrench in ``xfrc_applied`` of the object (world frame,
at the centre of mass) held constant across them, all inside MuJoCo: either ``mujoco.rollout`` (one
call for every env, ctrl + xfrc_applied as its control vector, MuJoCo's C++ threads) or a Python
thread pool calling ``mj_step2`` / ``mj_step(n - 1)`` / ``mj_step1`` per env (MuJoCo releases the
GIL inside). ``benchmarks/env.py`` measures the two.

What the env reads of the new state - body frames and velocities, fingertips, the object and its
contacts with each hand body and the table - is the scene's read-out sensors
(``hoic.sim.scene.add_readout_sensors``), so it comes back with the step as ``sensordata``:

* rollout: the substeps run on ``physics_model``, the same scene without the sensors (computing
  and copying them at every substep is a large share of the physics: docs/physics.md); then one more
  ``mujoco.rollout`` step of every env from the new state on the read-out model: the scene with
  the sensors, whose step does no solver iteration and has no friction, joint limits,
  equality constraints, actuation, passive forces, gravity or auto-reset (``readout_model``).
  MuJoCo computes sensors in the forward pass at the start of ``mj_step``, i.e. of the state
  *before* that step's integration, and every read-out sensor is a position or velocity sensor
  (checked when the sim is built), so the sensor data of that step is exactly the new state's
  whatever its dynamics do; the step's own integration is discarded. Those forward passes run in
  MuJoCo's threads and replace a Python loop per env; the stripped-down step makes the read-out
  cheaper (docs/physics.md).
* threads: ``mj_step1`` after the substeps computes the position and velocity sensors.

Either way every position, contact and velocity read belongs to the returned ``qpos``/``qvel``,
and the decoding into the batched arrays that the observation and rewards read (``SimFrame``)
is array operations on (E, nsensordata) and one compiled loop for the contact selection.
"""

from __future__ import annotations

import copy
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from hoic.geometry import cross, cross_1
from hoic.sim.scene import CONTACT_SLOT_SIZE, SceneIndex

_BAD = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)
_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
_CONTROL = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED


@dataclass
class SimFrame:
    """Simulator state of every env after a step or reset (world frame, SI units).

    Shapes (E envs, K = max_contacts):
        qpos (E, 34), qvel (E, 32): MuJoCo state (hand first, then the object's free joint:
            position, quaternion wxyz; linear velocity of the object origin in world, angular
            velocity in the object frame - MuJoCo's convention; use ``object_angvel``).
        body_pos (E, 16, 3), body_rot (E, 16, 3, 3): palm + phalanges (HandKinematics order).
        body_vel (E, 16, 6): angular velocity and linear velocity of the body frame's origin.
        tip_pos (E, 5, 3): fingertip sites.
        object_pos (E, 3), object_rot (E, 3, 3): object frame; object_com (E, 3).
        object_cvel (E, 6): object angular velocity and linear velocity of its centre of mass.
        contact_pos (E, K, 3), contact_normal (E, K, 3): contacts of the object with the hand or
            the table, normal pointing from the other body into the object; contact_dist (E, K)
            signed distance (m, < 0 = overlap); contact_hand_body (E, K): index into the 16 hand
            bodies (0 for a table contact); contact_support (E, K) bool: a table contact;
            contact_valid (E, K) bool: slot in use.
        contact_overflow (E,): object contacts dropped (a hand body's or the table's beyond its
            sensor slots, then beyond K; the deepest are kept).
        unstable (E,): MuJoCo reported a bad qacc/qpos/qvel (it resets such data itself).
    """

    qpos: np.ndarray
    qvel: np.ndarray
    body_pos: np.ndarray
    body_rot: np.ndarray
    body_vel: np.ndarray
    tip_pos: np.ndarray
    object_pos: np.ndarray
    object_rot: np.ndarray
    object_com: np.ndarray
    object_cvel: np.ndarray
    contact_pos: np.ndarray
    contact_normal: np.ndarray
    contact_dist: np.ndarray
    contact_hand_body: np.ndarray
    contact_support: np.ndarray
    contact_valid: np.ndarray
    contact_overflow: np.ndarray
    unstable: np.ndarray

    @classmethod
    def empty(cls, num_envs: int, max_contacts: int) -> SimFrame:
        E, K = num_envs, max_contacts
        z = np.zeros
        return cls(
            z((E, 34)),
            z((E, 32)),
            z((E, 16, 3)),
            z((E, 16, 3, 3)),
            z((E, 16, 6)),
            z((E, 5, 3)),
            z((E, 3)),
            z((E, 3, 3)),
            z((E, 3)),
            z((E, 6)),
            z((E, K, 3)),
            z((E, K, 3)),
            z((E, K)),
            z((E, K), np.int64),
            z((E, K), bool),
            z((E, K), bool),
            z(E, np.int64),
            z(E, bool),
        )

    @property
    def object_angvel(self) -> np.ndarray:
        """(E, 3) world angular velocity of the object."""
        return self.object_cvel[:, :3]

    @property
    def object_linvel(self) -> np.ndarray:
        """(E, 3) world linear velocity of the object frame origin (d/dt of object_pos)."""
        return self.qvel[:, 26:29]

    def contact_other_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Velocity (E, K, 3) of the other body's material point at each contact and that body's
        angular velocity (E, K, 3), world frame: the hand body's rigid velocity field from cvel,
        zero for the (static) table and for unused slots."""
        cv = np.take_along_axis(self.body_vel, self.contact_hand_body[..., None], axis=1)
        origin = np.take_along_axis(self.body_pos, self.contact_hand_body[..., None], axis=1)
        v = cv[..., 3:] + cross(cv[..., :3], self.contact_pos - origin)
        moving = (self.contact_valid & ~self.contact_support)[..., None]
        return np.where(moving, v, 0.0), np.where(moving, cv[..., :3], 0.0)

    def contact_relative_velocity(self, e: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For the contacts (env ``e``, slot ``k``) (flat index arrays, n,): velocity of the
        object's material point minus the other body's at the contact point (n, 3) and the
        object's angular velocity minus the other body's (n, 3), world frame."""
        e, k = np.asarray(e, np.int64), np.asarray(k, np.int64)
        v, w = np.empty((len(e), 3)), np.empty((len(e), 3))
        _relative_velocity(e, k, self.contact_pos, self.contact_support, self.contact_hand_body, self.body_vel,
                           self.body_pos, self.object_cvel, self.object_com, v, w)  # fmt: skip
        return v, w

    def object_point_velocity(self, points: np.ndarray) -> np.ndarray:
        """World velocity (E, K, 3) of the object's material points ``points`` (E, K, 3)."""
        r = points - self.object_com[:, None]
        w = np.broadcast_to(self.object_cvel[:, None, :3], r.shape)
        return self.object_cvel[:, None, 3:] + cross(w, r)


def readout_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of the scene for the read-out step (module docstring): the same geometry and sensors,
    the cheapest constraint solve (its result is discarded). Refuses a scene with a sensor that
    needs the acceleration stage, whose value the cheap solve would change."""
    vel = int(mujoco.mjtStage.mjSTAGE_VEL)
    late = [i for i in range(model.nsensor) if model.sensor_needstage[i] > vel]
    if late:
        raise ValueError(f"read-out sensors {late} need the acceleration stage")
    m = copy.copy(model)
    # no solver iterations, frictionless single-row contacts, the explicit integrator and no passive
    # or gravity forces: none of them reaches a position or velocity sensor (the step's dynamics
    # are thrown away), and each costs time in every env's read-out
    m.opt.iterations = 0
    m.opt.ls_iterations = 0
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.geom_condim[:] = 1
    d = mujoco.mjtDisableBit
    for flag in (d.mjDSBL_WARMSTART, d.mjDSBL_ISLAND, d.mjDSBL_LIMIT, d.mjDSBL_FRICTIONLOSS,
                 d.mjDSBL_EQUALITY, d.mjDSBL_ACTUATION, d.mjDSBL_AUTORESET, d.mjDSBL_SPRING,
                 d.mjDSBL_DAMPER, d.mjDSBL_EULERDAMP, d.mjDSBL_GRAVITY, d.mjDSBL_CLAMPCTRL):  # fmt: skip
        m.opt.disableflags |= int(flag)
    return m


class _RawBuffers:
    """Per-env copies of the new states (E leading), filled by the stepper."""

    def __init__(self, E: int, m: mujoco.MjModel):
        self.qpos, self.qvel = np.zeros((E, m.nq)), np.zeros((E, m.nv))
        self.sensordata = np.zeros((E, m.nsensordata))
        self.unstable = np.zeros(E, bool)


class BatchSim:
    """``num_envs`` MjData of one model, stepped in parallel by ``num_threads`` threads.

    Args:
        model: the scene (``hoic.sim.scene.build_scene``).
        index: its ids (``SceneIndex.from_model``).
        num_envs: number of parallel instances.
        max_contacts: object contacts kept per env (K).
        num_threads: worker threads; 0 = one per CPU core.
        stepper: "rollout" (``mujoco.rollout``: the substeps of all envs and the read-out
            step in MuJoCo's own C++ thread pool) or
            "threads" (a Python thread pool running ``mj_step2``, ``mj_step(n-1)``, ``mj_step1``
            per env). benchmarks/env.py measures both; rollout wins on the shared 2-core machine
            because its threads never wait for Python's GIL.
        interpolate: the PD targets move linearly from the last step's to the new ones over the
            substeps (the first step after ``set_state`` holds them): a stiff servo then follows the
            reference's motion instead of a staircase that jumps once per policy step.
        physics_model: ``model`` without the read-out sensors (``build_scene(..., readout=False)``)
            for the rollout stepper's substeps; None: ``model`` itself (the same result, slower).
        warp_device: stepper "warp" (``hoic.sim.warp_backend``: MuJoCo Warp, the GPU engine): its
            device ("cuda:0", "cpu"); None = the first CUDA device, else the CPU.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        index: SceneIndex,
        num_envs: int,
        max_contacts: int = 32,
        num_threads: int = 0,
        stepper: str = "rollout",
        interpolate: bool = False,
        physics_model: mujoco.MjModel | None = None,
        warp_device: str | None = None,
    ):
        if stepper not in ("rollout", "threads", "warp"):
            raise ValueError(f"stepper must be 'rollout', 'threads' or 'warp', got {stepper!r}")
        self.model = model
        self.index = index
        self.num_envs = num_envs
        self.max_contacts = max_contacts
        self.stepper = stepper
        # threads: one persistent MjData per env; rollout: the state vectors are the envs and
        # one scratch MjData computes each new state's kinematics in turn (cache-friendly)
        self._datas = [mujoco.MjData(model) for _ in range(num_envs if stepper == "threads" else 1)]
        self.frame = SimFrame.empty(num_envs, max_contacts)
        n = num_threads or os.cpu_count() or 1
        self.num_threads = max(1, min(n, num_envs))
        bounds = np.linspace(0, num_envs, self.num_threads + 1).astype(int)
        self._chunks = [range(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]
        self._pool = None
        self._rollout = None
        self._warp = None
        if stepper != "threads":  # the envs' states as state vectors (rollout's layout)
            self._state = np.zeros((num_envs, mujoco.mj_stateSize(model, _STATE)))
            prefix = (
                mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL
            )
            assert mujoco.mj_stateSize(model, prefix) == self._state.shape[1]  # time, qpos, qvel only
            self._rejected = np.zeros(num_envs, bool)
        if stepper == "warp":
            from hoic.sim.warp_backend import WarpStepper

            self._warp = WarpStepper(model, num_envs, index.n_substeps, index.object_body, warp_device)
        if stepper == "threads" and self.num_threads > 1:
            self._pool = ThreadPoolExecutor(self.num_threads)
        if stepper == "rollout":
            from mujoco import rollout

            self._rollout = rollout.Rollout(nthread=self.num_threads if self.num_threads > 1 else 0)
            self._physics = model if physics_model is None else physics_model
            if (self._physics.nq, self._physics.nv, self._physics.nu) != (model.nq, model.nv, model.nu):
                raise ValueError("physics_model is not the same scene as model")
            self._readout_model = readout_model(model)
            self._readout_datas = [mujoco.MjData(self._readout_model) for _ in range(self.num_threads)]
            self._readout_state = np.zeros((num_envs, 1, self._state.shape[1]))
            self._sensordata = np.zeros((num_envs, 1, model.nsensordata))
            self._physics_datas = [mujoco.MjData(self._physics) for _ in range(self.num_threads)]
            # every buffer in the exact shape mujoco.rollout runs on, so that its Python wrapper's
            # checks and tiling (a millisecond of Python per step) can be skipped
            self._control = np.zeros((num_envs, index.n_substeps, mujoco.mj_stateSize(model, _CONTROL)))
            self._readout_control = np.zeros((num_envs, 1, self._control.shape[2]))
            self._physics_list = [self._physics] * num_envs
            self._readout_list = [self._readout_model] * num_envs
            self._trajectory = np.zeros((num_envs, index.n_substeps, self._state.shape[1]))
        self._ctrl = np.zeros((num_envs, model.nu))
        self._wrench = np.zeros((num_envs, 6))
        self.interpolate = interpolate
        self._prev_ctrl = np.zeros((num_envs, model.nu))  # the targets a step starts from
        self._fresh = np.ones(num_envs, bool)  # no targets yet since set_state: hold the new ones
        # substep k of n reaches (k + 1) / n of the way from the previous targets to the new ones
        n = index.n_substeps
        self._ramp = (np.arange(1, n + 1) / n) if interpolate else np.ones(1)
        self._obj = index.object_body
        self._readout = index.readout
        self._raw = _RawBuffers(num_envs, model)
        self._all_rows = np.arange(num_envs)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None

    def __del__(self):  # a pool left open keeps its threads alive
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    def env_data(self, e: int) -> mujoco.MjData:
        """An MjData holding env ``e``'s current state with kinematics and contacts computed
        (threads: the env's own; rollout: the shared scratch data, valid until the next call)."""
        if self.stepper == "threads":
            return self._datas[e]
        d = self._datas[0]
        self._load(e, d)
        mujoco.mj_step1(self.model, d)
        return d

    @property
    def ctrl(self) -> np.ndarray:
        """(E, nu) PD targets of the last step."""
        return self._ctrl

    @property
    def wrench(self) -> np.ndarray:
        """(E, 6) compensation wrench of the last step (world, at the centre of mass)."""
        return self._wrench

    def physics_state(self) -> np.ndarray:
        """(E, n) MuJoCo full physics state (mjSTATE_FULLPHYSICS) of every env."""
        if self.stepper != "threads":
            return self._state.copy()
        out = np.empty((self.num_envs, mujoco.mj_stateSize(self.model, _STATE)))
        for e, d in enumerate(self._datas):
            mujoco.mj_getState(self.model, d, out[e], _STATE)
        return out

    def control_vector(self) -> np.ndarray:
        """(E, n) the last step's ctrl + xfrc_applied as one mjSTATE_CTRL | XFRC_APPLIED vector
        (``mujoco.rollout``'s control layout)."""
        nu = self.model.nu
        c = np.zeros((self.num_envs, mujoco.mj_stateSize(self.model, _CONTROL)))
        c[:, :nu] = self._ctrl
        w0 = nu + 6 * self._obj
        c[:, w0 : w0 + 6] = self._wrench
        return c

    def control_sequence(self) -> np.ndarray:
        """(E, n_substeps, n) the last step's ctrl + xfrc_applied at each of its substeps (the PD
        targets as ``interpolate`` ramped them, the wrench of each update; ``control_vector``'s
        layout): what a replay of the step applies."""
        if self._rollout is not None:
            return self._control.copy()
        c = np.repeat(self.control_vector()[:, None], self.index.n_substeps, axis=1)
        if self.interpolate:
            c[:, :, : self.model.nu] = self._ramped_ctrl()
        return c

    def _ramped_ctrl(self) -> np.ndarray:
        """(E, n_substeps or 1, nu) the PD targets of each substep: ``_ramp`` of the way from the
        step's starting targets to the new ones."""
        p = self._prev_ctrl[:, None]
        return p + self._ramp[None, :, None] * (self._ctrl[:, None] - p)

    def _load(self, e: int, d: mujoco.MjData) -> None:
        mujoco.mj_setState(self.model, d, self._state[e], _STATE)
        d.ctrl[:] = self._ctrl[e]
        d.xfrc_applied[self._obj] = self._wrench[e]

    # ------------------------------------------------------------------------------------------
    def set_state(self, env_ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, sensed=None) -> None:
        """Put envs ``env_ids`` into the given state (rows of qpos (n, 34), qvel (n, 32)), with
        no applied wrench and cleared warnings, and compute their kinematics and contacts.

        A state MuJoCo would reject (NaN, beyond mjMAXVAL) becomes the model's qpos0 at rest, as
        MuJoCo's own check resets it, and stays flagged ``unstable`` until the next set_state.
        ``sensed``: ``sense(qpos, qvel)`` of these states, computed before (the rollout stepper then
        skips its read-out step; the others ignore it)."""
        m = self.model
        ids = np.asarray(env_ids, int)
        self._ctrl[ids] = 0.0
        self._fresh[ids] = True
        self._wrench[ids] = 0.0
        if self._rollout is not None:
            if len(ids):
                self._set_rows(ids, *(self.sense(qpos, qvel) if sensed is None else sensed))
        else:
            for row, e in enumerate(ids):
                d = self._datas[e if self.stepper == "threads" else 0]
                mujoco.mj_resetData(m, d)
                d.qpos[:] = qpos[row]
                d.qvel[:] = qvel[row]
                mujoco.mj_step1(m, d)
                self._gather(e, d)
                if self.stepper != "threads":
                    mujoco.mj_getState(m, d, self._state[e], _STATE)
                    # a state MuJoCo rejected (NaN, huge) stays flagged until the next set_state
                    self._rejected[e] = self._raw.unstable[e]
        if self._warp is not None:
            self._warp.set_rows(ids, self._raw.qpos[ids], self._raw.qvel[ids])
        self._assemble(ids)

    def sense(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(state vectors (n, nstate), read-out sensor data (n, nsensordata), rejected (n,)) of the
        states qpos (n, nq), qvel (n, nv): one read-out step of all of them in MuJoCo's threads (no
        Python per state; the same sensors as ``mj_step1``), no env touched (rollout stepper)."""
        m, nq = self.model, self.model.nq
        qpos, qvel = np.asarray(qpos, float), np.asarray(qvel, float)
        n = len(qpos)
        big = mujoco.mjMAXVAL  # MuJoCo rejects a state with a larger entry, or NaN
        rejected = ~(np.abs(qpos) <= big).all(axis=1) | ~(np.abs(qvel) <= big).all(axis=1)
        state = np.zeros((n, self._state.shape[1]))  # time 0, qpos, qvel
        state[:, 1 : 1 + nq] = np.where(rejected[:, None], m.qpos0, qpos)
        state[:, 1 + nq :] = np.where(rejected[:, None], 0.0, qvel)
        sensordata = np.zeros((n, 1, m.nsensordata))
        # the read-out model's discarded step: sensors of the state it starts from (_step_rollout)
        self._rollout.rollout([self._readout_model] * n, self._readout_datas, state,
                              np.zeros((n, 1, self._control.shape[2])), control_spec=_CONTROL, nstep=1,
                              state=np.zeros((n, 1, state.shape[1])), sensordata=sensordata,
                              skip_checks=True)  # fmt: skip
        return state, sensordata[:, 0], rejected

    def _set_rows(self, ids: np.ndarray, state: np.ndarray, sensordata: np.ndarray, rejected: np.ndarray) -> None:
        """Envs ``ids`` take the state vectors and sensor data of ``sense``."""
        nq = self.model.nq
        self._state[ids] = state
        r = self._raw
        r.qpos[ids], r.qvel[ids] = state[:, 1 : 1 + nq], state[:, 1 + nq :]
        r.sensordata[ids] = sensordata
        r.unstable[ids] = self._rejected[ids] = rejected

    def step(self, ctrl: np.ndarray, wrench: np.ndarray, wrench_update=None, updates: int = 1) -> SimFrame:
        """One policy step of every env: PD targets ``ctrl`` (E, nu) and the object wrench
        ``wrench`` (E, 6: force N, torque N m, world frame, at the centre of mass).

        ``updates`` > 1 (rollout stepper): the substeps run in that many equal chunks and
        ``wrench_update(j, qpos, qvel)`` gives the wrench (E, 6) of chunk j >= 1 from the states
        (E, nq), (E, nv) at its start (a controller faster than the policy); ``wrench`` is chunk
        0's, and ``self.wrench`` afterwards the mean applied over the step."""
        self._prev_ctrl[:] = np.where(self._fresh[:, None], ctrl, self._ctrl)
        self._fresh[:] = False
        self._ctrl[:] = ctrl
        self._wrench[:] = wrench
        if updates > 1:
            if self._rollout is None or wrench_update is None or self.index.n_substeps % updates:
                raise ValueError(
                    f"wrench updates within a step need the rollout stepper, an update function and "
                    f"substeps ({self.index.n_substeps}) divisible by updates ({updates})"
                )
            self._step_rollout(wrench_update, int(updates))
        elif self._rollout is not None:
            self._step_rollout()
        elif self._warp is not None:
            self._step_warp()
        elif self._pool is None:
            self._run(self._chunks[0])
        else:
            for f in [self._pool.submit(self._run, c) for c in self._chunks]:
                f.result()
        self._assemble(slice(None))
        return self.frame

    def _step_rollout(self, wrench_update=None, updates: int = 1) -> None:
        m, n, nu = self.model, self.index.n_substeps, self.model.nu
        c = self._control
        c[:, :, :nu] = self._ramped_ctrl()
        w0 = nu + 6 * self._obj  # xfrc_applied rows follow ctrl in the control vector
        c[:, :, w0 : w0 + 6] = self._wrench[:, None]
        t0 = self._state[:, 0].copy()
        ro = self._rollout
        if updates == 1:
            ro.rollout(self._physics_list, self._physics_datas, self._state, c, control_spec=_CONTROL, nstep=n,
                       state=self._trajectory, skip_checks=True)  # fmt: skip
            self._state[:] = self._trajectory[:, -1]
        else:
            k, nq, nv = n // updates, m.nq, m.nv
            chunk = np.empty((self.num_envs, k, c.shape[2]))  # contiguous, as rollout reads it
            traj = np.empty((self.num_envs, k, self._state.shape[1]))
            mean = np.zeros_like(self._wrench)
            for j in range(updates):
                chunk[:] = c[:, j * k : (j + 1) * k]
                if j > 0:
                    q, v = self._state[:, 1 : 1 + nq], self._state[:, 1 + nq : 1 + nq + nv]
                    chunk[:, :, w0 : w0 + 6] = np.asarray(wrench_update(j, q, v))[:, None]
                mean += chunk[:, 0, w0 : w0 + 6] / updates
                ro.rollout(self._physics_list, self._physics_datas, self._state, chunk, control_spec=_CONTROL,
                           nstep=k, state=traj, skip_checks=True)  # fmt: skip
                self._state[:] = traj[:, -1]
                c[:, j * k : (j + 1) * k, w0 : w0 + 6] = chunk[:, :, w0 : w0 + 6]
            self._wrench[:] = mean
        # the read-out step: its sensor data is the new state's (its integration is discarded)
        self._readout_control[:] = c[:, -1:]
        ro.rollout(self._readout_list, self._readout_datas, self._state, self._readout_control,
                   control_spec=_CONTROL, nstep=1, state=self._readout_state, sensordata=self._sensordata,
                   skip_checks=True)  # fmt: skip
        r, nq, nv = self._raw, m.nq, m.nv
        r.qpos[:] = self._state[:, 1 : 1 + nq]  # state vectors begin with time, qpos, qvel
        r.qvel[:] = self._state[:, 1 + nq : 1 + nq + nv]
        r.sensordata[:] = self._sensordata[:, 0]
        # MuJoCo resets a diverging simulation (bad qacc) to qpos0 and time 0 and goes on
        t_end = self._state[:, 0]
        reset = ~(t_end > t0 + (n - 0.5) * m.opt.timestep) | ~np.isfinite(self._state).all(axis=1)
        r.unstable[:] = reset | self._rejected

    def _step_warp(self) -> None:
        ramp = np.ascontiguousarray(self._ramped_ctrl().swapaxes(0, 1))  # (n or 1, E, nu)
        qpos, qvel, sensordata, overflowed = self._warp.step(ramp, self._wrench)
        r, nq = self._raw, self.model.nq
        r.qpos[:], r.qvel[:], r.sensordata[:] = qpos, qvel, sensordata
        self._state[:, 0] += self.index.n_substeps * self.model.opt.timestep
        self._state[:, 1 : 1 + nq] = qpos
        self._state[:, 1 + nq :] = qvel
        finite = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
        r.unstable[:] = overflowed | ~finite | self._rejected

    def _run(self, envs: range) -> None:
        m, n, obj = self.model, self.index.n_substeps, self._obj
        for e in envs:
            d = self._datas[e]
            d.xfrc_applied[obj] = self._wrench[e]
            if self.interpolate:
                p, dc = self._prev_ctrl[e], self._ctrl[e] - self._prev_ctrl[e]
                d.ctrl[:] = p + self._ramp[0] * dc
                mujoco.mj_step2(m, d)
                for a in self._ramp[1:]:
                    d.ctrl[:] = p + a * dc
                    mujoco.mj_step(m, d)
            else:
                d.ctrl[:] = self._ctrl[e]
                mujoco.mj_step2(m, d)
                if n > 1:
                    mujoco.mj_step(m, d, n - 1)
            mujoco.mj_step1(m, d)
            self._gather(e, d)

    def _gather(self, e: int, d: mujoco.MjData) -> None:
        """Copy env e's new state and sensor data (after ``mj_step1``) into the batch buffers."""
        r = self._raw
        r.qpos[e] = d.qpos
        r.qvel[e] = d.qvel
        r.sensordata[e] = d.sensordata
        w = d.warning
        r.unstable[e] = w[_BAD[0]].number > 0 or w[_BAD[1]].number > 0 or w[_BAD[2]].number > 0

    def _assemble(self, ids: np.ndarray | slice) -> None:
        """Decode the read-out sensors of envs ``ids`` into ``self.frame`` (array operations)."""
        r, f, K, ro = self._raw, self.frame, self.max_contacts, self._readout
        sd = r.sensordata[ids]
        n = len(sd)

        def block(name):
            a, b = ro.blocks[name]
            return sd[:, a:b]

        f.qpos[ids] = r.qpos[ids]
        f.qvel[ids] = r.qvel[ids]
        f.body_pos[ids] = block("body_pos").reshape(n, -1, 3)
        # rows of the sensor block are the x, y, z axes: the rotation's columns
        f.body_rot[ids] = block("body_rot").reshape(n, -1, 3, 3).swapaxes(-1, -2)
        f.body_vel[ids] = np.concatenate(
            [block("body_angvel").reshape(n, -1, 3), block("body_linvel").reshape(n, -1, 3)], axis=2
        )
        f.tip_pos[ids] = block("tip_pos").reshape(n, -1, 3)
        f.object_pos[ids] = block("object_pos")
        f.object_rot[ids] = block("object_rot").reshape(n, 3, 3).swapaxes(-1, -2)
        f.object_com[ids] = block("object_com")
        f.object_cvel[ids] = np.concatenate([block("object_angvel"), block("object_linvel")], axis=1)
        f.unstable[ids] = r.unstable[ids]
        # object contacts: each sensor's slots hold its deepest ones; the deepest K over all kept
        slots = block("contact").reshape(n, ro.num_contact_slots, CONTACT_SLOT_SIZE)
        rows = self._all_rows if isinstance(ids, slice) else np.asarray(ids, np.int64)
        _decode_contacts(slots, ro.contact_body, ro.first_slots, ro.slots_per_sensor, K, rows,
                         f.contact_valid, f.contact_dist, f.contact_pos, f.contact_normal,
                         f.contact_hand_body, f.contact_support, f.contact_overflow)  # fmt: skip


# Why compiled: a dozen gathers, cross products and masks per step whose fixed cost per call, at tens
# of envs, was a tenth of the reward wiring's time.
@numba.njit(cache=True)
def _relative_velocity(e, k, pos, support, hand_body, body_vel, body_pos, object_cvel, object_com, v, w):
    """v, w (n, 3): ``SimFrame.contact_relative_velocity`` of the contacts (e[i], k[i]): the object's
    point velocity cvel_lin + w_obj x (p - com) less the hand body's cv_lin + w_b x (p - origin)
    (nothing for the table), and w_obj less w_b."""
    d, c = np.empty(3), np.empty(3)
    for i in range(e.shape[0]):
        a, s = e[i], k[i]
        for m in range(3):
            d[m] = pos[a, s, m] - object_com[a, m]
        cross_1(object_cvel[a, :3], d, c)
        for m in range(3):
            v[i, m] = object_cvel[a, 3 + m] + c[m]
            w[i, m] = object_cvel[a, m]
        if not support[a, s]:
            b = hand_body[a, s]
            for m in range(3):
                d[m] = pos[a, s, m] - body_pos[a, b, m]
            cross_1(body_vel[a, b, :3], d, c)
            for m in range(3):
                v[i, m] -= body_vel[a, b, 3 + m] + c[m]
                w[i, m] -= body_vel[a, b, m]


# Why compiled: the selection below is a dozen small array operations (sort, gathers, masks) per
# step whose fixed cost per call, at tens of envs, was a tenth of the env's Python time.
@numba.njit(cache=True)
def _decode_contacts(slots, contact_body, first_slots, slots_per_sensor, K, rows,
                     valid, dist, pos, normal, hand_body, support, overflow):  # fmt: skip
    """Contact sensor slots (n, S, CONTACT_SLOT_SIZE: found, dist, pos, normal) of n envs -> the
    deepest K contacts of each into rows ``rows`` of the SimFrame arrays: slot order by depth
    (stable; unused slots last), the owner's hand body (0 for the table) and whether it is the
    table, and the contacts dropped (a sensor's beyond its slots, then any beyond K)."""
    n, S = slots.shape[0], slots.shape[1]
    k = min(K, S)
    key = np.empty(S)
    for i in range(n):
        row = rows[i]
        found = 0
        for j in range(S):
            if slots[i, j, 0] > 0:
                key[j] = slots[i, j, 1]
                found += 1
            else:
                key[j] = np.inf
        order = np.argsort(key, kind="mergesort")
        for c in range(K):
            valid[row, c] = False
        for c in range(k):
            j = order[c]
            used = slots[i, j, 0] > 0
            owner = contact_body[j]
            valid[row, c] = used
            dist[row, c] = slots[i, j, 1]
            for m in range(3):
                pos[row, c, m] = slots[i, j, 2 + m]
                normal[row, c, m] = slots[i, j, 5 + m]  # from side 1 (hand body, table) into the object
            hand_body[row, c] = max(owner, 0)
            support[row, c] = used and owner < 0
        dropped = 0.0
        for t in range(len(first_slots)):
            dropped += max(slots[i, first_slots[t], 0] - slots_per_sensor[t], 0.0)
        overflow[row] = int(dropped) + max(found - K, 0)
