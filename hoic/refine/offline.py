"""Refinement (Sec. 3, 4.1): the trained policy run deterministically over a kinematic sequence.

One simulated hand + object (``ImitationEnv`` with one env, the training scene and action map)
follows the kinematic estimate q~_t, o~_t: at frame t the policy sees the simulated state and the
kinematic frames t+1..t+N (Eq. 2), its mean action gives the PD targets around frame t+1 and the
compensation wrench (Eq. 3), 15 substeps at 450 Hz reach frame t+1, whose simulated hand pose,
object pose, contacts, surface-contact-model forces, compensation and residual wrench are the
refined frame t+1.

* Frame 0 is the kinematic pose (and its finite-difference velocity): the initialisation.
* When the simulation diverges (NaN, bad accelerations, huge velocities) or, with
  ``reset_on_deviation``, drifts past the env's termination thresholds (``env.termination``:
  object position / rotation, mean hand joint error), the frame it reached is replaced by a
  re-initialisation from that frame's kinematic pose: ``resets[t] = True``, counted in
  ``num_resets`` and logged. Reset frames (and frame 0) carry no contacts and zero wrenches.
* Lookahead at the end: the future frames past the last one repeat the last frame (the env holds
  future indices at the clip end); velocities there are one-sided differences.
* Tracking losses (``lost`` in kinematic.npz) are followed as they are: the tracker holds the last
  good pose through a loss; a jump when tracking resumes ends in a reset if it is too large.

Offline (``refine_sequence``, ``refine_file``): one env over the whole sequence as one reference
clip. Streaming (``StreamingRefiner``): one kinematic frame in, refined frames out with an N-frame
lookahead (frame t is emitted when frame t + N has arrived, frame 0 with frame N + 1); the env's
reference is a sliding window [t - 2, t + N + 1] that holds every value the step reads (the base
object controller's feed-forward is a second difference), so the
output equals the offline one exactly (tests/test_refine.py checks it bit for bit).

``results/<obj>/<cap>/refined.npz`` (T frames, K contacts over all frames; world frame, SI units)::

    hand_pose (T, 26), object_pose (T, 7)          refined motion (CONTRIBUTING.md layouts)
    resets (T,) bool, num_resets ()                re-initialisations (frame 0 is not one)
    reset_reason (T,) str                          why ("diverged" or the deviations past
                                                   env.termination), "" where no reset
    reward (T,)                                    r_t of the step that reached frame t (NaN at 0)
    compensation_force / compensation_torque (T, 3)  the policy's wrench on the object (N, N m)
    residual_force / residual_torque (T, 3)        what the contacts cannot explain (Sec. 3.2)
    net_contact_force / net_contact_torque (T, 3)  sum of the surface contact model's optimal
                                                   forces on the object and their torque about
                                                   the centre of mass (hand and table contacts)
    contact_frame (K,), contact_pos (K, 3), contact_normal (K, 3) (into the object),
    contact_force (K, 3) (sum over the contact's extended points, on the object),
    contact_hand_body (K,) (index into hand.HandKinematics().body_names, -1 = table)
    kinematic_lost (T,) bool, fps (), future_frames (), world_from_camera (4, 4) when known
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from hoic import config
from hoic.capture import CaptureError, save_npz
from hoic.learn import train
from hoic.learn.dataset import Reference, read_sequence
from hoic.sim.env import ImitationEnv

log = logging.getLogger(__name__)

WRENCH_KEYS = (
    "compensation_force",
    "compensation_torque",
    "residual_force",
    "residual_torque",
    "net_contact_force",
    "net_contact_torque",
)


@dataclass
class RefinedFrame:
    """One refined frame: ``index`` in the sequence, poses, the wrenches (name -> (3,), the
    refined.npz keys), contacts (k, ...) and whether it is a re-initialisation."""

    index: int
    hand_pose: np.ndarray
    object_pose: np.ndarray
    reset: bool
    reward: float
    wrench: dict[str, np.ndarray]
    contact_pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contact_normal: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contact_force: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contact_hand_body: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    reset_reason: str = ""


class Policy:
    """The exported TorchScript policy (``hoic.learn.train``): obs (1, D) float32 -> mean action (1, A).

    ``obs_dim`` / ``num_actions`` are the env's; a policy trained for another N or action layout
    fails here with one message naming the file."""

    def __init__(self, path: str | os.PathLike, obs_dim: int, num_actions: int):
        self.path = Path(path)
        if not self.path.is_file():
            raise CaptureError([f"{self.path}: policy not found (run the train stage)"])
        self.module = train.load_policy(self.path)
        try:
            with torch.inference_mode():
                out = self.module(torch.zeros((1, obs_dim)))
        except RuntimeError:
            out = None
        if out is None or tuple(out.shape) != (1, num_actions):
            raise CaptureError(
                [
                    f"{self.path}: the policy does not map a {obs_dim}-D observation to "
                    f"{num_actions} actions; it was trained with another env configuration "
                    "(env.future_frames, env.compensation, env.root_rotation)"
                ]
            )

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return self.module(torch.from_numpy(obs)).numpy().astype(np.float64)


class _WindowEnv(ImitationEnv):
    """``ImitationEnv`` whose reference can be replaced (the streaming window); the simulated
    state is kept."""

    def set_reference(self, reference: Reference, frame: int) -> None:
        self.ref = reference
        self._precompute_reference()
        self.frame_idx[:] = frame


def refinement_env(
    env: dict, object_controller_hz: float | None, object_controller_updates: int | None = None
) -> dict:
    """The policy's ``env`` section as refinement runs it: the base object controller's natural
    frequency set to ``object_controller_hz`` and its updates per policy step to
    ``object_controller_updates`` (config ``refine``; None: the policy's own). Refinement holds
    the simulated object closer to its reference than training needs: a wrench recomputed only
    once per policy step lets the hand's contacts turn a light object within the step (the
    measured effect: docs/refinement.md)."""
    ctl = dict(env.get("object_controller", {}))
    if object_controller_hz is not None:
        ctl["frequency_hz"] = float(object_controller_hz)
    if object_controller_updates is not None:
        ctl["updates_per_step"] = int(object_controller_updates)
    return {**env, "object_controller": ctl}


def make_env(
    reference: Reference,
    *,
    env: dict,
    rewards: dict | None,
    contact_model: dict | None,
    reset_on_deviation: bool = True,
    num_threads: int = 1,
) -> _WindowEnv:
    """One-env imitation env from config sections (``env`` as in config.yaml; its num_threads is
    replaced by ``num_threads``)."""
    cfg = {**env, "num_threads": num_threads}
    sim = train.make_env(
        reference, 1, 0, cfg, rewards, contact_model, _WindowEnv, terminate=reset_on_deviation
    )
    # the reward diagnostic with the trained policy's final definition (the curriculum's end)
    sim.rewards.iteration = int(sim.rewards.reward_cfg.curriculum.get("iterations", 0))
    return sim


def window_reference(
    hand_pose: np.ndarray, object_pose: np.ndarray, fps: float, object_xml: str, table_height: float | None
) -> Reference:
    """Frames (W >= 2) -> one reference clip (velocities, finger angles in range, unit quaternions)."""
    return Reference.from_motion(
        hand_pose, object_pose, fps, object_xml, table_height, lost=None, min_clip_frames=2
    )


class _Stepper:
    """The step shared by offline and streaming refinement (one env, local frame indices)."""

    def __init__(self, env: _WindowEnv, policy: Policy):
        self.env = env
        self.policy = policy

    def start(self, local: int, index: int, reset: bool) -> RefinedFrame:
        """(Re-)initialise the simulation from the reference frame ``local`` (pose and velocity)."""
        self.env.reset_to([0], [local])
        return self._frame(index, reset, np.nan, None)

    def advance(self, index: int) -> RefinedFrame:
        """One policy step to the next frame (``index`` = its sequence number)."""
        env = self.env
        res = env.step(self.policy(env.observe()))
        if res.terminated[0]:  # diverged, or drifted past the termination thresholds
            frame = self._frame(index, True, float(res.reward[0]), None, reset_to=int(env.frame_idx[0]))
            frame.reset_reason = reset_reason(res, env.thresholds)
            return frame
        return self._frame(index, False, float(res.reward[0]), res)

    def _frame(
        self, index: int, reset: bool, reward: float, res, reset_to: int | None = None
    ) -> RefinedFrame:
        env = self.env
        if reset_to is not None:
            env.reset_to([0], [reset_to])
        zero = {k: np.zeros(3) for k in WRENCH_KEYS}
        frame = RefinedFrame(index, env.hand_pose()[0], env.object_pose()[0], reset, reward, zero)
        if res is None:
            return frame
        fr = env.frame
        phys = env.rewards.contact_model_result
        frame.wrench["compensation_force"] = res.wrench[0, :3].copy()
        frame.wrench["compensation_torque"] = res.wrench[0, 3:].copy()
        frame.wrench["residual_force"] = res.residual[0, :3].copy()
        frame.wrench["residual_torque"] = res.residual[0, 3:].copy()
        c = env.contacts(0)
        force = env.rewards.contact_forces(0, c["hand_body"] < 0)  # support contacts: no hand body
        if len(phys.forces):
            frame.wrench["net_contact_force"] = phys.forces.sum(axis=0)
            frame.wrench["net_contact_torque"] = np.cross(phys.points - fr.object_com[0], phys.forces).sum(
                axis=0
            )
        frame.contact_pos, frame.contact_normal = c["pos"], c["normal"]
        frame.contact_force, frame.contact_hand_body = force, c["hand_body"].astype(np.int64)
        return frame


def reset_reason(res, thresholds: dict) -> str:
    """Why env 0 of a step result was re-initialised: "diverged" or the deviations past the
    termination thresholds, e.g. "object_position 0.112 > 0.1"."""
    if res.diverged[0]:
        return "diverged"
    out = []
    for key, term in (
        ("object_position", "object_position_error"),
        ("object_rotation", "object_rotation_error"),
        ("hand_joint", "hand_joint_error"),
    ):
        v = float(res.terms[term][0])
        if not np.isfinite(v) or v > thresholds[key]:
            out.append(f"{key} {v:.3g} > {thresholds[key]:g}")
    return ", ".join(out) or "deviation"


def stack_frames(frames: list[RefinedFrame]) -> dict[str, np.ndarray]:
    """Refined frames (in order) -> the refined.npz arrays (module docstring)."""
    idx = [f.index for f in frames]
    if idx != list(range(len(frames))):
        raise ValueError("refined frames must be consecutive from 0")
    out = {
        "hand_pose": np.stack([f.hand_pose for f in frames]),
        "object_pose": np.stack([f.object_pose for f in frames]),
        "resets": np.array([f.reset for f in frames], bool),
        "reward": np.array([f.reward for f in frames]),
    }
    for k in WRENCH_KEYS:
        out[k] = np.stack([f.wrench[k] for f in frames])
    out["num_resets"] = np.int64(out["resets"].sum())
    out["reset_reason"] = np.array([f.reset_reason for f in frames])
    n = [len(f.contact_pos) for f in frames]
    out["contact_frame"] = np.repeat(np.arange(len(frames)), n)
    for k in ("contact_pos", "contact_normal", "contact_force"):
        out[k] = np.concatenate([getattr(f, k) for f in frames]).reshape(-1, 3)
    out["contact_hand_body"] = np.concatenate([f.contact_hand_body for f in frames]).astype(np.int64)
    return out


def _check_motion(hand_pose: np.ndarray, object_pose: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    h = np.asarray(hand_pose, float)
    o = np.asarray(object_pose, float)
    if h.ndim != 2 or h.shape[1] != 26 or o.shape != (len(h), 7):
        raise CaptureError(
            [f"{name}: hand_pose {h.shape} / object_pose {o.shape}, expected (T, 26) / (T, 7)"]
        )
    if len(h) < 2:
        raise CaptureError([f"{name}: {len(h)} frame(s); refinement needs at least 2"])
    bad = np.flatnonzero(~(np.isfinite(h).all(axis=1) & np.isfinite(o).all(axis=1)))
    if bad.size:
        raise CaptureError([f"{name}: frame {bad[0]}: pose is not finite ({bad.size} frames)"])
    qn = np.linalg.norm(o[:, 3:], axis=1)
    bad = np.flatnonzero(qn < 1e-6)
    if bad.size:
        raise CaptureError([f"{name}: frame {bad[0]}: object quaternion is zero"])
    return h, o


def refine_sequence(
    hand_pose: np.ndarray,
    object_pose: np.ndarray,
    fps: float,
    object_xml: str | os.PathLike,
    policy_path: str | os.PathLike,
    *,
    table_height: float | None,
    env: dict,
    rewards: dict | None = None,
    contact_model: dict | None = None,
    reset_on_deviation: bool = True,
    num_threads: int = 1,
    log_every: int = 300,
    name: str = "sequence",
) -> dict[str, np.ndarray]:
    """Offline refinement of one kinematic sequence (T, 26) / (T, 7) -> refined.npz arrays.

    ``env`` / ``rewards`` / ``contact_model``: the config sections the policy was trained with."""
    h, o = _check_motion(hand_pose, object_pose, name)
    T = len(h)
    sim = make_env(
        window_reference(h, o, fps, str(object_xml), table_height),
        env=env,
        rewards=rewards,
        contact_model=contact_model,
        reset_on_deviation=reset_on_deviation,
        num_threads=num_threads,
    )
    try:
        stepper = _Stepper(sim, Policy(policy_path, sim.obs_dim, sim.num_actions))
        frames = [stepper.start(0, 0, reset=False)]
        t0 = time.perf_counter()
        for t in range(1, T):
            frames.append(stepper.advance(t))
            if frames[-1].reset:
                log.warning(
                    "%s: frame %d: simulation re-initialised from the kinematic pose (%s)",
                    name,
                    t,
                    frames[-1].reset_reason,
                )
            if log_every and (t % log_every == 0 or t == T - 1):
                el = time.perf_counter() - t0
                log.info(
                    "%s: frame %d/%d, %.0f frames/s, ETA %.0f s, %d resets",
                    name,
                    t + 1,
                    T,
                    t / el,
                    el / t * (T - 1 - t),
                    sum(f.reset for f in frames),
                )
    finally:
        sim.close()
    return stack_frames(frames)


class StreamingRefiner:
    """Real-time refinement: ``push`` one kinematic frame at a time, get the refined frames that
    became ready (N-frame lookahead: frame t comes out once frame t + N is in; frame 0 with frame
    N + 1); ``finish`` at the end of the sequence emits the rest (the lookahead past the last
    frame repeats it). Given the same frames, the output equals ``refine_sequence``'s exactly.

    Args: as ``refine_sequence``; ``env["future_frames"]`` is N."""

    def __init__(
        self,
        object_xml: str | os.PathLike,
        policy_path: str | os.PathLike,
        fps: float,
        *,
        table_height: float | None,
        env: dict,
        rewards: dict | None = None,
        contact_model: dict | None = None,
        reset_on_deviation: bool = True,
        num_threads: int = 1,
        name: str = "stream",
    ):
        self.object_xml = str(object_xml)
        self.policy_path = policy_path
        self.fps = float(fps)
        self.table_height = table_height
        self.N = int(config.with_defaults("env", env)["future_frames"])
        self.name = name
        self._env_args = dict(
            env=env,
            rewards=rewards,
            contact_model=contact_model,
            reset_on_deviation=reset_on_deviation,
            num_threads=num_threads,
        )
        self._hand: list[np.ndarray] = []  # received frames from index self._base on
        self._obj: list[np.ndarray] = []
        self._base = 0
        self._received = 0
        # scene and policy are built now, before the first frame (a placeholder reference: a
        # hand above a resting object), so that no frame waits for them
        hold = np.zeros((2, 26))
        hold[:, 2] = 0.3
        rest = np.tile([0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0], (2, 1))
        sim = make_env(
            window_reference(hold, rest, self.fps, self.object_xml, table_height), **self._env_args
        )
        self._stepper = _Stepper(sim, Policy(policy_path, sim.obs_dim, sim.num_actions))
        self._started = False
        self._t = 0  # the frame the simulation is at (or starts at)
        self.num_resets = 0
        self.finished = False

    @property
    def received(self) -> int:
        """Kinematic frames pushed so far."""
        return self._received

    @property
    def delay_frames(self) -> int:
        """Frames between a kinematic frame's arrival and its refined frame (N)."""
        return self.N

    def push(self, hand_pose: np.ndarray, object_pose: np.ndarray) -> list[RefinedFrame]:
        """Add the next kinematic frame; returns the refined frames now ready (maybe none)."""
        if self.finished:
            raise RuntimeError(f"{self.name}: push after finish")
        h, o = _check_motion(
            np.vstack([hand_pose, hand_pose]),
            np.vstack([object_pose, object_pose]),
            f"{self.name}: frame {self._received}",
        )
        self._hand.append(h[0])
        self._obj.append(o[0])
        self._received += 1
        out: list[RefinedFrame] = []
        while self._received - 1 >= self._t + self.N + 1:  # the next step's lookahead has arrived
            out += self._step(last=None)
        return out

    def finish(self) -> list[RefinedFrame]:
        """End of the sequence: refine the remaining frames with the last frame repeated."""
        if self.finished:
            return []
        T = self._received
        if T < 2:
            raise CaptureError([f"{self.name}: {T} frame(s); refinement needs at least 2"])
        out: list[RefinedFrame] = []
        while self._t < T - 1:
            out += self._step(last=T - 1)
        self.finished = True
        self.close()
        return out

    def close(self) -> None:
        self._stepper.env.close()

    def _window(self, t: int, last: int | None) -> tuple[Reference, int]:
        """Reference frames [t - 2, t + N + 1] (clamped to what exists) and t's index in it; frames
        before t - 2 are no longer needed and are dropped (the acceleration at t needs velocities
        at t - 1 and t + 1, the velocity at t - 1 needs frame t - 2)."""
        s = max(t - 2, 0)
        drop = s - self._base
        if drop > 0:
            del self._hand[:drop], self._obj[:drop]
            self._base = s
        e = min(t + self.N + 1, self._received - 1 if last is None else last)
        a, b = s - self._base, e - self._base + 1
        ref = window_reference(
            np.array(self._hand[a:b]), np.array(self._obj[a:b]), self.fps, self.object_xml, self.table_height
        )
        return ref, t - s

    def _step(self, last: int | None) -> list[RefinedFrame]:
        out = []
        t = self._t
        if not self._started:
            ref, local = self._window(0, last)
            self._stepper.env.set_reference(ref, local)
            out.append(self._stepper.start(local, 0, reset=False))
            self._started = True
        ref, local = self._window(t, last)
        self._stepper.env.set_reference(ref, local)
        frame = self._stepper.advance(t + 1)
        if frame.reset:
            self.num_resets += 1
            log.warning(
                "%s: frame %d: simulation re-initialised from the kinematic pose (%s)",
                self.name,
                t + 1,
                frame.reset_reason,
            )
        self._t = t + 1
        out.append(frame)
        return out


def read_kinematic(path: str | os.PathLike, hand_key: str = "hand_pose") -> dict[str, np.ndarray]:
    """kinematic.npz (``hoic.object.canonical.write_kinematic``): hand_pose, object_pose, fps,
    optional lost and world_from_camera, read and checked by ``hoic.learn.dataset.read_sequence``
    (finite poses, fps > 0, consistent frame counts); errors name the file and the field.
    ``hand_key``: the array read as ``hand_pose``; "auto": heuristic.npz's
    ``reference_hand_pose`` (the contact-aware PD reference) where the file has one, else
    ``hand_pose``."""
    return read_sequence(
        path, hand_key, min_frames=2, missing="kinematic sequence not found (run the track stage)"
    )


def refine_file(
    kinematic: str | os.PathLike,
    policy: str | os.PathLike,
    object_xml: str | os.PathLike,
    out: str | os.PathLike,
    *,
    table_height: float | None,
    reset_on_deviation: bool = True,
    num_threads: int = 1,
    torch_threads: int = 1,
    log_every: int = 300,
    object_controller_hz: float | None = None,
    object_controller_updates: int | None = None,
    live: dict | None = None,  # noqa: ARG001 - the ``refine`` section's settings of ``hoic live``
) -> dict:
    """The refine stage: work/<obj>/<cap>/kinematic.npz -> results/<obj>/<cap>/refined.npz (atomic).
    ``kinematic`` may be the capture's heuristic.npz instead (``package.source: heuristic``): its
    contact-aware ``reference_hand_pose`` and object poses are the reference then.

    The simulation is the policy's (its bundle, ``hoic.learn.train.policy_config``); keyword
    arguments after ``table_height``: config.yaml's ``refine`` section. Returns a summary (frames,
    resets and their frames, frames/s)."""
    kin = read_kinematic(kinematic, hand_key="auto")
    sections = train.policy_config(policy)
    env = refinement_env(sections["env"], object_controller_hz, object_controller_updates)
    rewards, contact_model = sections["rewards"], sections["contact_model"]
    torch.set_num_threads(max(1, int(torch_threads)))
    fps = float(kin["fps"])
    t0 = time.perf_counter()
    arrays = refine_sequence(
        kin["hand_pose"],
        kin["object_pose"],
        fps,
        object_xml,
        policy,
        table_height=table_height,
        env=env,
        rewards=rewards,
        contact_model=contact_model,
        reset_on_deviation=reset_on_deviation,
        num_threads=num_threads,
        log_every=log_every,
        name=str(kinematic),
    )
    seconds = time.perf_counter() - t0
    T = len(arrays["hand_pose"])
    arrays["kinematic_lost"] = kin.get("lost", np.zeros(T, bool)).astype(bool)
    arrays["fps"] = np.float64(fps)
    arrays["future_frames"] = np.int64(config.with_defaults("env", env)["future_frames"])
    if "world_from_camera" in kin:
        arrays["world_from_camera"] = kin["world_from_camera"]
    save_npz(out, **arrays)
    summary = {
        "frames": T,
        "resets": int(arrays["num_resets"]),
        "reset_frames": np.flatnonzero(arrays["resets"]).tolist(),
        "reset_reasons": sorted(set(arrays["reset_reason"][arrays["resets"]].tolist())),
        "refine_fps": T / max(seconds, 1e-9),
        "mean_reward": float(np.nanmean(arrays["reward"])),
        "mean_residual_force": float(np.linalg.norm(arrays["residual_force"], axis=1).mean()),
        "mean_compensation_force": float(np.linalg.norm(arrays["compensation_force"], axis=1).mean()),
    }
    log.info("%s: %s", out, summary)
    return summary
