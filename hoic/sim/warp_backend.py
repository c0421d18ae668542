"""The GPU engine behind ``env.backend: warp``: the same scene stepped by MuJoCo Warp
(``mujoco_warp``, PyPI ``mujoco-warp``) in E worlds on one device (a CUDA GPU, else the CPU).

It is a stepper of ``hoic.sim.batch.BatchSim``: per policy step it takes the PD target ramp and
the object wrench, runs the substeps on the device and returns the new qpos, qvel and the read-out
sensors' data (``hoic.sim.scene.add_readout_sensors``: MuJoCo Warp implements the same sensors,
the contact sensors included), which ``BatchSim`` decodes exactly as it decodes the C engine's.
So everything downstream (observation, rewards, the contact-model QP, terminations) is one code
path for both engines; it runs in numpy on the host (the readout comes back once per policy step).

Differences from the C engine (tests/sim/test_warp.py states the parity; docs/physics.md the
measurements): MuJoCo Warp computes in float32, and a world whose contacts or constraint rows
overflow the preallocated buffers (``nconmax`` / ``njmax`` per world) is marked unstable (the env
resets it) rather than silently losing constraints.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

# contacts and constraint rows allocated per world: the scene has up to a few dozen contacts
# (4-6 rows each with condim 3/4 pyramids) plus the hand's joint limits
NCONMAX = 128
NJMAX = 768


def available() -> bool:
    """Whether ``mujoco_warp`` can be imported here."""
    try:
        import mujoco_warp  # noqa: F401
    except ImportError:
        return False
    return True


class WarpStepper:
    """E worlds of one scene on one MuJoCo Warp device.

    Args:
        model: the scene with its read-out sensors (``build_scene``).
        num_envs: worlds.
        n_substeps: physics steps per policy step.
        object_body: the object's body id (the wrench goes to its ``xfrc_applied``).
        device: a warp device ("cuda:0", "cpu"); None = the first CUDA device, else the CPU.
    """

    def __init__(self, model: mujoco.MjModel, num_envs: int, n_substeps: int, object_body: int, device=None):
        try:
            import warp as wp

            wp.config.quiet = True  # no banner and (log level) no per-kernel load lines in the logs
            wp.config.log_level = wp.LOG_WARNING
            import mujoco_warp as mjw
        except ImportError as e:
            raise ImportError(
                "env.backend: warp needs the mujoco-warp package (pip install -e '.[warp]')"
            ) from e
        self.wp, self.mjw = wp, mjw
        wp.init()
        self.device = device or ("cuda:0" if wp.is_cuda_available() else "cpu")
        self.num_envs, self.n_substeps, self.object_body = num_envs, n_substeps, object_body
        self.nq, self.nv, self.nu, self.nbody = model.nq, model.nv, model.nu, model.nbody
        # the substeps compute no sensors (as the C engine's physics_model); the read-out pass does
        physics = copy.copy(model)
        physics.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
        with wp.ScopedDevice(self.device):
            self._m_physics = mjw.put_model(physics)
            self._m_readout = mjw.put_model(model)
            self._d = mjw.make_data(model, nworld=num_envs, nconmax=NCONMAX, njmax=NJMAX)
            self._ctrl = wp.zeros((n_substeps, num_envs, model.nu), dtype=float)
        self._xfrc = np.zeros((num_envs, model.nbody, 6), np.float32)
        self.qpos = np.zeros((num_envs, model.nq))
        self.qvel = np.zeros((num_envs, model.nv))

    def set_rows(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Put worlds ``ids`` into (qpos, qvel) with no solver warm start (as ``mj_resetData``)."""
        d = self._d
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        warm = d.qacc_warmstart.numpy()
        warm[ids] = 0.0
        with self.wp.ScopedDevice(self.device):
            d.qpos.assign(self.qpos.astype(np.float32))
            d.qvel.assign(self.qvel.astype(np.float32))
            d.qacc_warmstart.assign(warm)

    def step(
        self, ctrl_ramp: np.ndarray, wrench: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Run the substeps: ``ctrl_ramp`` (n or 1, E, nu) the targets of each substep (one row:
        held), ``wrench`` (E, 6) on the object. Returns qpos (E, nq), qvel (E, nv), sensordata
        (E, nsensordata) of the new state and overflowed (E,) bool."""
        wp, mjw, d = self.wp, self.mjw, self._d
        self._xfrc[:, self.object_body] = wrench
        ramp = np.broadcast_to(ctrl_ramp, (self.n_substeps, self.num_envs, self.nu))
        with wp.ScopedDevice(self.device):
            self._ctrl.assign(np.ascontiguousarray(ramp, np.float32))
            d.xfrc_applied.assign(self._xfrc)
            d.overflow.zero_()
            for k in range(self.n_substeps):
                wp.copy(d.ctrl, self._ctrl[k])
                mjw.step(self._m_physics, d)
            mjw.step1(self._m_readout, d)  # kinematics, contacts and sensors of the new state
            self.qpos[:] = d.qpos.numpy()
            self.qvel[:] = d.qvel.numpy()
            sensordata = d.sensordata.numpy().astype(float)
            overflowed = d.overflow.numpy() != 0
        return self.qpos.copy(), self.qvel.copy(), sensordata, overflowed
