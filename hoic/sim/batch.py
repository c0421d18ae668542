"""Many MuJoCo instances of one scene stepped in parallel, with no Python inside a substep.

One policy step = ``n_substeps`` physics steps (15 at 450 Hz / 30 Hz) with the PD targets in
``ctrl`` (held, or with ``interpolate`` moved linearly from the last step's targets to the new ones
across the substeps) and the compensation wrench in ``xfrc_applied`` of the object (world frame,
at the centre of mass) held constant across them, all inside MuJoCo: either ``mujoco.rollout`` (one
call for every env, ctrl + xfrc_applied as its control vector, MuJoCo's C++ threads) or a Python
thread pool calling ``mj_step2`` / ``mj_step(n - 1)`` per env (MuJoCo releases the GIL inside).
Either way each env's own MjData then holds the new state after ``mj_step1`` (kinematics,
contacts, ``cvel``), so every position, contact and velocity read belongs to the returned
``qpos``/``qvel``. ``benchmarks/env.py`` measures the two.

After every step the per-env results are gathered into batched arrays (``SimFrame``) that the
observation and rewards read with array math.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np

from hoic.sim.scene import OBJECT, SceneIndex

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
        body_cvel (E, 16, 6): MuJoCo cvel (angular; linear at ``hand_com``).
        hand_com (E, 3): centre of mass of the hand's kinematic tree (cvel's reference point).
        tip_pos (E, 5, 3): fingertip sites.
        object_pos (E, 3), object_rot (E, 3, 3): object frame; object_com (E, 3).
        object_cvel (E, 6): object angular velocity and linear velocity of its centre of mass.
        contact_pos (E, K, 3), contact_normal (E, K, 3): contacts of the object with the hand or
            the table, normal pointing from the other body into the object; contact_dist (E, K)
            signed distance (m, < 0 = overlap); contact_hand_body (E, K): index into the 16 hand
            bodies (0 for a table contact); contact_support (E, K) bool: a table contact;
            contact_valid (E, K) bool: slot in use.
        contact_overflow (E,): object contacts dropped beyond K (the deepest K are kept).
        unstable (E,): MuJoCo reported a bad qacc/qpos/qvel (it resets such data itself).
    """

    qpos: np.ndarray
    qvel: np.ndarray
    body_pos: np.ndarray
    body_rot: np.ndarray
    body_cvel: np.ndarray
    hand_com: np.ndarray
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
            z((E, 3)),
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
        cv = np.take_along_axis(self.body_cvel, self.contact_hand_body[..., None], axis=1)
        r_h = self.contact_pos - self.hand_com[:, None]
        v = cv[..., 3:] + np.cross(cv[..., :3], r_h)
        moving = (self.contact_valid & ~self.contact_support)[..., None]
        return np.where(moving, v, 0.0), np.where(moving, cv[..., :3], 0.0)

    def contact_relative_velocity(self, e: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For the contacts (env ``e``, slot ``k``) (flat index arrays, n,): velocity of the
        object's material point minus the other body's at the contact point (n, 3) and the
        object's angular velocity minus the other body's (n, 3), world frame."""
        p = self.contact_pos[e, k]
        moving = (~self.contact_support[e, k])[:, None]
        cv = self.body_cvel[e, self.contact_hand_body[e, k]]
        v_other = np.where(moving, cv[:, 3:] + np.cross(cv[:, :3], p - self.hand_com[e]), 0.0)
        w_other = np.where(moving, cv[:, :3], 0.0)
        oc = self.object_cvel[e]
        v_obj = oc[:, 3:] + np.cross(oc[:, :3], p - self.object_com[e])
        return v_obj - v_other, oc[:, :3] - w_other

    def object_point_velocity(self, points: np.ndarray) -> np.ndarray:
        """World velocity (E, K, 3) of the object's material points ``points`` (E, K, 3)."""
        r = points - self.object_com[:, None]
        w = np.broadcast_to(self.object_cvel[:, None, :3], r.shape)
        return self.object_cvel[:, None, 3:] + np.cross(w, r)


class _RawBuffers:
    """Per-env copies of MjData arrays (E leading), filled by the stepping threads."""

    def __init__(self, E: int, m: mujoco.MjModel, capacity: int):
        z = np.zeros
        self.qpos, self.qvel = z((E, m.nq)), z((E, m.nv))
        self.xpos, self.xmat, self.xipos = z((E, m.nbody, 3)), z((E, m.nbody, 9)), z((E, m.nbody, 3))
        self.cvel, self.subtree_com = z((E, m.nbody, 6)), z((E, 3))
        self.site_xpos = z((E, m.nsite, 3))
        self.unstable, self.ncon = z(E, bool), z(E, np.int64)
        self.geom = z((E, capacity, 2), np.int64)
        self.pos, self.normal, self.dist = z((E, capacity, 3)), z((E, capacity, 3)), z((E, capacity))


class BatchSim:
    """``num_envs`` MjData of one model, stepped in parallel by ``num_threads`` threads.

    Args:
        model: the scene (``hoic.sim.scene.build_scene``).
        index: its ids (``SceneIndex.from_model``).
        num_envs: number of parallel instances.
        max_contacts: object contacts kept per env (K).
        num_threads: worker threads; 0 = one per CPU core.
        stepper: "rollout" (``mujoco.rollout``: the substeps of all envs in MuJoCo's own C++
            thread pool, then per env one ``mj_step1`` for the new state's kinematics and
            contacts) or "threads" (a Python thread pool running ``mj_step2``, ``mj_step(n-1)``,
            ``mj_step1`` per env). benchmarks/env.py measures both; rollout wins on the shared
            2-core machine because its threads never wait for Python's GIL.
        interpolate: the PD targets move linearly from the last step's to the new ones over the
            substeps (the first step after ``set_state`` holds them): a stiff servo then follows the
            reference's motion instead of a staircase that jumps once per policy step.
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
    ):
        if stepper not in ("rollout", "threads"):
            raise ValueError(f"stepper must be 'rollout' or 'threads', got {stepper!r}")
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
        if stepper == "threads" and self.num_threads > 1:
            self._pool = ThreadPoolExecutor(self.num_threads)
        if stepper == "rollout":
            from mujoco import rollout

            self._rollout = rollout.Rollout(nthread=self.num_threads if self.num_threads > 1 else 0)
            self._rollout_datas = [mujoco.MjData(model) for _ in range(self.num_threads)]
            self._state = np.zeros((num_envs, mujoco.mj_stateSize(model, _STATE)))
            prefix = (
                mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL
            )
            assert mujoco.mj_stateSize(model, prefix) == 1 + model.nq + model.nv  # state layout
            steps = index.n_substeps if interpolate else 1
            self._control = np.zeros((num_envs, steps, mujoco.mj_stateSize(model, _CONTROL)))
            self._trajectory = None
            self._rejected = np.zeros(num_envs, bool)
        self._ctrl = np.zeros((num_envs, model.nu))
        self._wrench = np.zeros((num_envs, 6))
        self.interpolate = interpolate
        self._prev_ctrl = np.zeros((num_envs, model.nu))  # the targets a step starts from
        self._fresh = np.ones(num_envs, bool)  # no targets yet since set_state: hold the new ones
        # substep k of n reaches (k + 1) / n of the way from the previous targets to the new ones
        n = index.n_substeps
        self._ramp = (np.arange(1, n + 1) / n) if interpolate else np.ones(1)
        self._hand_bodies = index.hand_bodies
        self._tips = index.tip_sites
        self._obj = index.object_body
        self._palm = index.palm_body
        self._gclass = index.geom_class
        self._ghand = index.geom_hand_body
        self._raw_capacity = max(4 * max_contacts, 64)
        self._raw = _RawBuffers(num_envs, model, self._raw_capacity)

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
        if self.stepper == "rollout":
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

    def _load(self, e: int, d: mujoco.MjData) -> None:
        mujoco.mj_setState(self.model, d, self._state[e], _STATE)
        d.ctrl[:] = self._ctrl[e]
        d.xfrc_applied[self._obj] = self._wrench[e]

    # ------------------------------------------------------------------------------------------
    def set_state(self, env_ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Put envs ``env_ids`` into the given state (rows of qpos (n, 34), qvel (n, 32)), with
        no applied wrench and cleared warnings, and compute their kinematics and contacts."""
        m = self.model
        ids = np.asarray(env_ids, int)
        self._ctrl[ids] = 0.0
        self._fresh[ids] = True
        self._wrench[ids] = 0.0
        for row, e in enumerate(ids):
            d = self._datas[e if self.stepper == "threads" else 0]
            mujoco.mj_resetData(m, d)
            d.qpos[:] = qpos[row]
            d.qvel[:] = qvel[row]
            mujoco.mj_step1(m, d)
            self._gather(e, d)
            if self._rollout is not None:
                mujoco.mj_getState(m, d, self._state[e], _STATE)
                # a state MuJoCo rejected (NaN, huge) stays flagged until the next set_state
                self._rejected[e] = self._raw.unstable[e]
        self._assemble(ids)

    def step(self, ctrl: np.ndarray, wrench: np.ndarray) -> SimFrame:
        """One policy step of every env: PD targets ``ctrl`` (E, nu) and the object wrench
        ``wrench`` (E, 6: force N, torque N m, world frame, at the centre of mass)."""
        self._prev_ctrl[:] = np.where(self._fresh[:, None], ctrl, self._ctrl)
        self._fresh[:] = False
        self._ctrl[:] = ctrl
        self._wrench[:] = wrench
        if self._rollout is not None:
            self._step_rollout()
        elif self._pool is None:
            self._run(self._chunks[0])
        else:
            for f in [self._pool.submit(self._run, c) for c in self._chunks]:
                f.result()
        self._assemble(slice(None))
        return self.frame

    def _step_rollout(self) -> None:
        m, n, nu = self.model, self.index.n_substeps, self.model.nu
        c = self._control
        p = self._prev_ctrl[:, None]
        c[:, :, :nu] = p + self._ramp[None, :, None] * (self._ctrl[:, None] - p)
        w0 = nu + 6 * self._obj  # xfrc_applied rows follow ctrl in the control vector
        c[:, :, w0 : w0 + 6] = self._wrench[:, None]
        t0 = self._state[:, 0].copy()
        self._trajectory, _ = self._rollout.rollout(
            m, self._rollout_datas, self._state, c, control_spec=_CONTROL, nstep=n, state=self._trajectory
        )
        self._state[:] = self._trajectory[:, -1]
        # MuJoCo resets a diverging simulation (bad qacc) to qpos0 and time 0 and goes on
        dt = m.opt.timestep
        reset = ~(self._state[:, 0] > t0 + (n - 0.5) * dt) | ~np.isfinite(self._state).all(axis=1)
        # the new states' kinematics, contacts and cvel, one env after the other in the scratch
        # data (hot loop: locals only; qpos/qvel come straight from the state vectors, which
        # begin with time, qpos, qvel; ctrl and xfrc_applied do not enter mj_step1)
        r, d, state = self._raw, self._datas[0], self._state
        nq, nv = m.nq, m.nv
        r.qpos[:] = state[:, 1 : 1 + nq]
        r.qvel[:] = state[:, 1 + nq : 1 + nq + nv]
        set_state, step1 = mujoco.mj_setState, mujoco.mj_step1
        xpos, xmat, xipos, cvel, sub, site = r.xpos, r.xmat, r.xipos, r.cvel, r.subtree_com, r.site_xpos
        ncon, geom, pos, normal, dist = r.ncon, r.geom, r.pos, r.normal, r.dist
        palm, cap = self._palm, self._raw_capacity
        for e in range(self.num_envs):
            set_state(m, d, state[e], _STATE)
            step1(m, d)
            xpos[e] = d.xpos
            xmat[e] = d.xmat
            xipos[e] = d.xipos
            cvel[e] = d.cvel
            sub[e] = d.subtree_com[palm]
            site[e] = d.site_xpos
            nc = d.ncon
            ncon[e] = nc
            if nc:
                k = min(nc, cap)
                con = d.contact
                geom[e, :k] = con.geom[:k]
                pos[e, :k] = con.pos[:k]
                normal[e, :k] = con.frame[:k, :3]
                dist[e, :k] = con.dist[:k]
        r.unstable[:] = reset | self._rejected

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
        """Copy env e's raw arrays into the batch buffers (in the worker thread, while the other
        threads step: whole-array copies only, the selection happens batched in ``_assemble``)."""
        r = self._raw
        r.qpos[e] = d.qpos
        r.qvel[e] = d.qvel
        r.xpos[e] = d.xpos
        r.xmat[e] = d.xmat
        r.xipos[e] = d.xipos
        r.cvel[e] = d.cvel
        r.subtree_com[e] = d.subtree_com[self._palm]
        r.site_xpos[e] = d.site_xpos
        w = d.warning
        r.unstable[e] = w[_BAD[0]].number > 0 or w[_BAD[1]].number > 0 or w[_BAD[2]].number > 0
        n = min(d.ncon, self._raw_capacity)
        r.ncon[e] = d.ncon
        if n:
            con = d.contact
            r.geom[e, :n] = con.geom[:n]
            r.pos[e, :n] = con.pos[:n]
            r.normal[e, :n] = con.frame[:n, :3]
            r.dist[e, :n] = con.dist[:n]

    def _assemble(self, ids: np.ndarray | slice) -> None:
        """Batched selection of the raw buffers of envs ``ids`` into ``self.frame``."""
        r, f, K = self._raw, self.frame, self.max_contacts
        f.qpos[ids] = r.qpos[ids]
        f.qvel[ids] = r.qvel[ids]
        hb, obj = self._hand_bodies, self._obj
        f.body_pos[ids] = r.xpos[ids][:, hb]
        f.body_rot[ids] = r.xmat[ids][:, hb].reshape(-1, len(hb), 3, 3)
        f.body_cvel[ids] = r.cvel[ids][:, hb]
        f.hand_com[ids] = r.subtree_com[ids]
        f.tip_pos[ids] = r.site_xpos[ids][:, self._tips]
        f.object_pos[ids] = r.xpos[ids][:, obj]
        f.object_rot[ids] = r.xmat[ids][:, obj].reshape(-1, 3, 3)
        f.object_com[ids] = r.xipos[ids][:, obj]
        f.object_cvel[ids] = r.cvel[ids][:, obj]
        f.unstable[ids] = r.unstable[ids]
        # object contacts (with the hand or the table), deepest K first
        ncon_all = r.ncon[ids]
        ncon = np.minimum(ncon_all, self._raw_capacity)
        C = max(int(ncon.max(initial=0)), 1)  # only the columns some env uses
        g = r.geom[ids, :C]
        c1, c2 = self._gclass[g[..., 0]], self._gclass[g[..., 1]]
        used = np.arange(C)[None] < ncon[:, None]
        fwd = (c2 == OBJECT) & (c1 != OBJECT)  # MuJoCo's normal points from geom1 to geom2
        sel = used & (fwd | ((c1 == OBJECT) & (c2 != OBJECT)))
        key = np.where(sel, r.dist[ids, :C], np.inf)
        k = min(K, C)
        order = np.argsort(key, axis=1, kind="stable")[:, :k]

        def take(a):
            return np.take_along_axis(a, order.reshape(order.shape + (1,) * (a.ndim - 2)), axis=1)

        valid = take(sel)
        fw = take(fwd)
        other = np.where(fw, take(g[..., 0]), take(g[..., 1]))
        hand_body = self._ghand[other]
        f.contact_valid[ids] = False
        f.contact_valid[ids, :k] = valid
        f.contact_pos[ids, :k] = take(r.pos[ids, :C])
        f.contact_normal[ids, :k] = take(r.normal[ids, :C]) * np.where(fw, 1.0, -1.0)[..., None]
        f.contact_dist[ids, :k] = take(r.dist[ids, :C])
        f.contact_hand_body[ids, :k] = np.maximum(hand_body, 0)
        f.contact_support[ids, :k] = valid & (hand_body < 0)
        f.contact_overflow[ids] = np.maximum(sel.sum(axis=1) - K, 0) + (ncon_all - ncon)
