"""Mimic and physics rewards (paper Sec. 3.1, Eq. 4-9 and Sec. 3.2, Eq. 14): pure array functions,
batched over environments (leading axis B). Every weight and k comes from config.yaml ``rewards``.

    r = r_mimic * r_phys,   r_mimic = r_hand * r_object                                 (Eq. 4, 5)
    r_hand   = w_pose r_pose + w_joint r_joint + w_orient r_orient + w_vel r_vel           (Eq. 6)
    r_object = w_opose r_opose + w_ovel r_ovel                                              (Eq. 8)
    r_phys   = exp(-k_phys (||f_res|| + w_torque ||tau_res||))                              (Eq. 14)

Each term is r_x = exp(-k_x e_x) with the error e_x (units: rad, m, rad/s, m/s; see ``mimic_errors``):

    pose    ||q_fingers - q~_fingers||              finger joint angles (rad)
    joint   ||j - j~||                              3-D hand points, all concatenated (m)
    orient  sum_i angle(R_i^T R~_i)                 per bone (rad)
    vel     ||qdot - qdot~||                        hand velocity vector
    opos    ||p_obj - p~_obj||                      object position (m)
    orot    angle(o^-1 o~)                          object rotation (rad)
    ovel    ||(v, w) - (v~, w~)||                   object linear + world angular velocity

The object pose term combines position and rotation as their public implementation weights them
(position 0.2, rotation 0.4, velocity 0.1):  r_opose = (w_opos r_opos + w_orot r_orot) /
(w_opos + w_orot) and w_opose = w_opos + w_orot, so r_object = (w_opos r_opos + w_orot r_orot +
w_ovel r_ovel) / (w_opos + w_orot + w_ovel). Hand and object weights are each normalised to sum 1,
so a perfect imitation with zero residual gives r = 1 exactly.

Curriculum (the authors' public implementation): the hand k's pose 6 -> 1.3 and joint 12 -> 2.7
are loosened and k_phys 0.1 -> 1.1 sharpened, linearly in the PPO iteration over the first
``curriculum.iterations``, constant afterwards (``curriculum(iteration, cfg)``).

The returned dict of ``reward_terms`` uses the config names (pose, joint, orient, vel, opos, orot,
ovel, phys) plus the aggregates hand, opose, object, mimic, reward; the env logs them as
"reward/<name>".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numba
import numpy as np

from hoic import geometry

HAND_TERMS = ("pose", "joint", "orient", "vel")
OBJECT_TERMS = ("opos", "orot", "ovel")
MIMIC_TERMS = HAND_TERMS + OBJECT_TERMS  # the order of _mimic_errors' rows
TERMS = HAND_TERMS + OBJECT_TERMS + ("phys",)


class RewardConfigError(ValueError):
    """A bad ``rewards`` config section (unknown key, missing k, negative weight)."""


@dataclass(frozen=True)
class RewardConfig:
    """The ``rewards`` section of config.yaml (see hoic/config.schema.yaml for every key).

    weights: hand (pose, joint, orient, vel) and object (opos, orot, ovel) weights, >= 0;
    k: constant sharpness per term; curriculum: {"iterations": N, term: {"start", "end"}, ...}
    for the scheduled terms (a term is in k or in the curriculum, not both);
    torque_weight: w_torque of Eq. 14 (N per N m).
    """

    weights: Mapping[str, float] = field(default_factory=dict)
    k: Mapping[str, float] = field(default_factory=dict)
    curriculum: Mapping[str, object] = field(default_factory=dict)
    torque_weight: float = 10.0

    @classmethod
    def from_section(cls, **section) -> RewardConfig:
        """Build and check from the config section's keys (an unknown key is an error)."""
        unknown = set(section) - {"weights", "k", "curriculum", "torque_weight"}
        if unknown:
            raise RewardConfigError(f"rewards: unknown key(s) {sorted(unknown)}")
        cfg = cls(**section)
        cfg.check()
        return cfg

    def check(self) -> None:
        want_w = set(HAND_TERMS + OBJECT_TERMS)
        if set(self.weights) != want_w:
            raise RewardConfigError(
                f"rewards.weights: need exactly {sorted(want_w)}, got {sorted(self.weights)}"
            )
        for group in (HAND_TERMS, OBJECT_TERMS):
            if any(self.weights[t] < 0 for t in group) or sum(self.weights[t] for t in group) <= 0:
                raise RewardConfigError(f"rewards.weights: {group} must be >= 0 with a positive sum")
        sched = {t for t in self.curriculum if t != "iterations"}
        both = sched & set(self.k)
        missing = set(TERMS) - sched - set(self.k)
        extra = (sched | set(self.k)) - set(TERMS)
        if both or missing or extra:
            raise RewardConfigError(
                f"rewards: every term {list(TERMS)} needs one k (in k or curriculum): "
                f"in both {sorted(both)}, missing {sorted(missing)}, unknown {sorted(extra)}"
            )
        if sched and int(self.curriculum.get("iterations", 0)) < 0:
            raise RewardConfigError("rewards.curriculum.iterations must be >= 0")


def _as_config(cfg: RewardConfig | Mapping) -> RewardConfig:
    return cfg if isinstance(cfg, RewardConfig) else RewardConfig.from_section(**cfg)


def curriculum(iteration: int, cfg: RewardConfig | Mapping) -> dict[str, float]:
    """The k of every term at PPO ``iteration`` (0-based): constants from ``k``, scheduled terms
    interpolated linearly from start (iteration 0) to end (iteration >= curriculum.iterations)."""
    cfg = _as_config(cfg)
    ks = {t: float(v) for t, v in cfg.k.items()}
    n = int(cfg.curriculum.get("iterations", 0))
    a = 1.0 if n <= 0 else min(max(float(iteration) / n, 0.0), 1.0)
    for t, sched in cfg.curriculum.items():
        if t != "iterations":
            ks[t] = (1.0 - a) * float(sched["start"]) + a * float(sched["end"])  # exact at both ends
    return ks


@dataclass(frozen=True)
class MotionState:
    """One side (simulated, or the kinematic reference) of the mimic reward, B environments.

    finger_angles (B, F) rad; hand_points (B, J, 3) m (body/joint positions, world);
    bone_rot (B, N, 3, 3) world rotation of each bone; hand_vel (B, D) hand velocity vector (the
    same layout on both sides); object_pos (B, 3) m; object_quat (B, 4) wxyz;
    object_lin_vel (B, 3) m/s; object_ang_vel (B, 3) rad/s, world frame.
    """

    finger_angles: np.ndarray
    hand_points: np.ndarray
    bone_rot: np.ndarray
    hand_vel: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray
    object_lin_vel: np.ndarray
    object_ang_vel: np.ndarray


def mimic_errors(sim: MotionState, ref: MotionState) -> dict[str, np.ndarray]:
    """The error e_x (B,) behind each mimic term (Eq. 6-9), keyed by term name."""
    for name in MotionState.__dataclass_fields__:
        a, b = np.shape(getattr(sim, name)), np.shape(getattr(ref, name))
        if a != b:
            raise ValueError(f"mimic reward: {name} has shape {a} (simulated) but {b} (reference)")
    B = len(sim.finger_angles)
    flat = lambda x: np.asarray(x, float).reshape(B, -1)  # noqa: E731
    out = np.empty((len(MIMIC_TERMS), B))
    sides = [
        (
            flat(s.finger_angles),
            flat(s.hand_points),
            np.asarray(s.bone_rot, float).reshape(B, -1, 3, 3),
            flat(s.hand_vel),
            flat(s.object_pos),
            flat(s.object_quat),
            np.concatenate([flat(s.object_lin_vel), flat(s.object_ang_vel)], axis=1),
        )
        for s in (sim, ref)
    ]
    _mimic_errors(*(x for pair in zip(*sides, strict=True) for x in pair), out)
    return dict(zip(MIMIC_TERMS, out, strict=True))


@numba.njit(cache=True)
def _sq_dist(a, b) -> float:
    s = 0.0
    for j in range(a.shape[0]):
        d = a[j] - b[j]
        s += d * d
    return s


# Why compiled: seven errors over a dozen small arrays per policy step; as numpy operations their
# fixed cost per call was most of the reward's time at tens of envs.
@numba.njit(cache=True)
def _mimic_errors(fa, fa_r, hp, hp_r, br, br_r, hv, hv_r, op, op_r, oq, oq_r, ov, ov_r, out):
    """out (7, B): the errors of ``MIMIC_TERMS`` (the table in the module docstring), env by env."""
    for i in range(fa.shape[0]):
        out[0, i] = np.sqrt(_sq_dist(fa[i], fa_r[i]))
        out[1, i] = np.sqrt(_sq_dist(hp[i], hp_r[i]))
        s = 0.0
        for j in range(br.shape[1]):
            s += geometry.rot_angle_1(br[i, j], br_r[i, j])
        out[2, i] = s
        out[3, i] = np.sqrt(_sq_dist(hv[i], hv_r[i]))
        out[4, i] = np.sqrt(_sq_dist(op[i], op_r[i]))
        out[5, i] = geometry.quat_angle_1(oq[i], oq_r[i])
        out[6, i] = np.sqrt(_sq_dist(ov[i], ov_r[i]))


def physics_reward(f_res, tau_res, k_phys: float, torque_weight: float) -> np.ndarray:
    """r_phys = exp(-k_phys (||f_res|| + w_torque ||tau_res||)) (Eq. 14); f_res, tau_res (..., 3)."""
    f = np.linalg.norm(np.asarray(f_res, float), axis=-1)
    t = np.linalg.norm(np.asarray(tau_res, float), axis=-1)
    return np.exp(-k_phys * (f + torque_weight * t))


def reward_terms(
    sim: MotionState, ref: MotionState, f_res, tau_res, ks: Mapping[str, float], cfg: RewardConfig | Mapping
) -> dict[str, np.ndarray]:
    """Every reward term (B,) for one policy step.

    Args:
        sim, ref: simulated and reference motion at the same frame.
        f_res, tau_res: (B, 3) residual force (N) and torque (N m) of the contact model
            (``hoic.sim.contact_model``); for the w/o CM ablation, the compensation wrench.
        ks: k per term, from ``curriculum(iteration, cfg)``.
        cfg: the ``rewards`` config (weights, torque_weight).
    Returns: {pose, joint, orient, vel, opos, orot, ovel, phys, hand, opose, object, mimic, reward}.
    """
    cfg = _as_config(cfg)
    w = cfg.weights
    out = {t: np.exp(-ks[t] * e) for t, e in mimic_errors(sim, ref).items()}
    out["phys"] = physics_reward(f_res, tau_res, ks["phys"], cfg.torque_weight)
    out["hand"] = sum(w[t] * out[t] for t in HAND_TERMS) / sum(w[t] for t in HAND_TERMS)
    w_opose = w["opos"] + w["orot"]
    out["opose"] = (
        (w["opos"] * out["opos"] + w["orot"] * out["orot"]) / w_opose if w_opose > 0 else 0 * out["opos"]
    )
    out["object"] = (w_opose * out["opose"] + w["ovel"] * out["ovel"]) / (w_opose + w["ovel"])
    out["mimic"] = out["hand"] * out["object"]
    out["reward"] = out["mimic"] * out["phys"]
    return out
