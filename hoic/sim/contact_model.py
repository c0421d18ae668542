"""Surface contact model (paper Sec. 3.2): which part of the object's motion can hand contacts explain?

Pure array functions: no MjData, no I/O. Every vector is in ONE frame, the world frame (z up).

Interface (what the environment and the metrics call)
------------------------------------------------------
Inputs for one object (K contacts; shapes in brackets; SI units)::

    points       (K, 3)  contact points p_i (m)
    normals      (K, 3)  unit normals n_i pointing from the hand INTO the object (the direction
                         the hand pushes the object); normalised here, zero length is an error
    com          (3,)    object centre of mass c (m); lever arms are taken from it
    mass         float   object mass m (kg)
    inertia      (3, 3)  world-frame inertia about the COM (kg m^2); ``inertia_world`` builds it
    lin_acc      (3,)    COM linear acceleration vdot (m/s^2)
    ang_vel      (3,)    world angular velocity w (rad/s)
    ang_acc      (3,)    world angular acceleration wdot (rad/s^2)
    gravity      (3,)    gravity vector g (m/s^2), from the model (model.opt.gravity)
    mu           float   friction coefficient, the simulator's (one mu everywhere)
    rel_vel      (K, 3) | None   velocity of the object's material point at p_i minus that of the
                         other body (hand or table) at p_i (m/s); None = no E_rel
    rel_ang_vel  (K, 3) | None   object angular velocity minus the other body's (rad/s); used to
                         carry rel_vel to the extended points (v + w_rel x (p_ext - p_i))
    is_support   (K,) bool | None   True for object-environment (table) contacts
    compensation_force / compensation_torque (3,) | None   the policy's compensation wrench
                         (torque about the COM; MuJoCo's xfrc_applied acts at the COM); only
                         mode "none" uses it

``relative_velocity(points, com, obj_lin_vel, ang_vel, other_point_vel, other_ang_vel)`` gives
(rel_vel, rel_ang_vel) from the object's COM velocity and the other body's velocity at p_i.

Configuration (config.yaml ``contact_model``, passed as keyword arguments)::

    mode: "scm" | "pcm" | "none"   surface (5 points per contact), point (1), w/o CM ablation
    point_offset: 0.0025            m, distance of the 4 extra points along +-t1, +-t2
    support_contacts: true          use is_support contacts (table) to explain the wrench too
    rel_weight: 1.0                 weight of E_rel (the paper's E has 1)
    sliding_speed: 0.001            m/s; a contact sliding faster gets its pyramid turned to the
                                    sliding (see contact_geometry.pyramid_tangents)

Calls::

    surface_contact_model(points, normals, com, mass, inertia, lin_acc, ang_vel, ang_acc,
                          gravity, *, mu, rel_vel=None, rel_ang_vel=None, is_support=None,
                          compensation_force=None, compensation_torque=None,
                          mode="scm", point_offset=0.0025, support_contacts=True,
                          rel_weight=1.0) -> ContactModelResult
    surface_contact_model_batch(contact_env (K,) int, points (K,3), normals (K,3),
                          com (B,3), mass (B,), inertia (B,3,3), lin_acc (B,3), ang_vel (B,3),
                          ang_acc (B,3), gravity (3,) or (B,3), *, same keywords with
                          per-contact (K,...) and per-env (B,3) arrays) -> BatchContactModelResult
    phys_plausible(f_res, tau_res, mass, threshold=0.01, moving=None, in_contact=None) -> bool

``ContactModelResult``: points (P,3), normals (P,3), forces (P,3) net contact force at each
extended point (N), lambdas (P,4), f_target, tau_target, f_res, tau_res (3,) each, energy,
e_rel (floats). ``f_res = f_target - sum f_i``, ``tau_res = tau_target - sum (p_i - c) x f_i``;
with no contacts the residual is the target itself (held still: ||f_res|| = m |g|).
``BatchContactModelResult``: the same per environment with a leading B axis (forces/points flat
with ``point_env``). The physics reward ``hoic.sim.rewards.physics_reward(f_res, tau_res, ...)``
turns residuals into r_phys.

Support contacts: a resting object is held up by the table, not by the compensation force, so
table contacts (if the env passes them with ``is_support``) join the QP as ordinary contacts with
the same friction pyramid and extension; without them an object lying on the table would show a
residual m g. ``support_contacts: false`` drops them (the paper's "hand-object contacts" only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hoic.sim import qp
from hoic.sim.contact_geometry import (  # noqa: F401  (re-exported: the contact model's interface)
    ContactModelError,
    extended_contacts,
    friction_pyramid,
    inertia_world,
    pyramid_tangents,
    qp_terms,
    relative_velocity,
    tangent_basis,
    target_wrench,
    unit_normals,
)

MODES = ("scm", "pcm", "none")
_SUM = np.add.reduce


@dataclass(frozen=True)
class ContactModelResult:
    """One object's answer: extended points (P, 3) and their normals (P, 3), the net contact
    force at each (P, 3, N) and its pyramid multipliers (P, 4); the Newton-Euler target and the
    residual force / torque (3,) each (N, N m); the QP's optimum E and its E_rel part."""

    points: np.ndarray
    normals: np.ndarray
    forces: np.ndarray
    lambdas: np.ndarray
    f_target: np.ndarray
    tau_target: np.ndarray
    f_res: np.ndarray
    tau_res: np.ndarray
    energy: float
    e_rel: float


@dataclass(frozen=True)
class BatchContactModelResult:
    """``ContactModelResult`` for B environments: per-env arrays with a leading B, the extended
    points and their forces as one flat list with the environment of each point."""

    f_target: np.ndarray  # (B, 3)
    tau_target: np.ndarray  # (B, 3)
    f_res: np.ndarray  # (B, 3)
    tau_res: np.ndarray  # (B, 3)
    energy: np.ndarray  # (B,)
    e_rel: np.ndarray  # (B,)
    num_points: np.ndarray  # (B,) extended points per environment
    points: np.ndarray  # (P, 3) all extended points
    forces: np.ndarray  # (P, 3) net contact force at each
    point_env: np.ndarray  # (P,) environment of each point
    normals: np.ndarray  # (P, 3) contact normal of each extended point
    lambdas: np.ndarray  # (P, 4) friction-pyramid multipliers of each


def _check(name: str, x, shape: tuple) -> np.ndarray:
    """``x`` as a float array of ``shape`` (None = any length) with finite entries, or a clear error."""
    a = np.asarray(x, dtype=float)
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape, strict=True)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ContactModelError(f"contact model: {name} has shape {a.shape}, expected {want}")
    if not math.isfinite(_SUM(a.reshape(-1))):  # any NaN or inf makes the sum non-finite
        raise ContactModelError(f"contact model: {name} contains NaN or inf")
    return a


def _check_scalars(mu, mass) -> None:
    if not (np.isfinite(mu) and mu >= 0.0):
        raise ContactModelError(f"contact model: friction mu must be a finite number >= 0, not {mu}")
    if not np.all(np.isfinite(mass) & (np.asarray(mass) > 0.0)):
        raise ContactModelError(f"contact model: mass must be finite and > 0, not {mass}")


def _zeros_if_none(name: str, x, shape: tuple) -> np.ndarray:
    return np.zeros(shape) if x is None else _check(name, x, shape)


def surface_contact_model(
    points,
    normals,
    com,
    mass: float,
    inertia,
    lin_acc,
    ang_vel,
    ang_acc,
    gravity,
    *,
    mu: float,
    rel_vel=None,
    rel_ang_vel=None,
    is_support=None,
    compensation_force=None,
    compensation_torque=None,
    mode: str = "scm",
    point_offset: float = 0.0025,
    support_contacts: bool = True,
    rel_weight: float = 1.0,
    sliding_speed: float = 1e-3,
) -> ContactModelResult:
    """Net contact forces that best explain the object's motion, and the residual (Sec. 3.2).

    Solves min E_force + E_torque + E_rel (Eq. 10-13) over the friction-pyramid multipliers of
    the extended contact points, exactly (``hoic.sim.qp.solve``). Shapes in the module docstring.
    Mode "none" (the w/o CM ablation) has no contact model: the residual is the compensation
    wrench itself, so r_phys then penalises the compensation magnitude. The batch of one of
    ``surface_contact_model_batch`` (one implementation of the model).
    """
    com = _check("com", com, (3,))
    points = np.zeros((0, 3)) if mode == "none" else _check("points", points, (None, 3))
    K = len(points)
    one = lambda name, x: None if x is None else _check(name, x, (3,))[None]  # noqa: E731
    r = surface_contact_model_batch(
        np.zeros(K, int),
        points,
        normals,
        com[None],
        mass,
        _check("inertia", inertia, (3, 3))[None],
        one("lin_acc", lin_acc),
        one("ang_vel", ang_vel),
        one("ang_acc", ang_acc),
        gravity,
        mu=mu,
        rel_vel=rel_vel,
        rel_ang_vel=rel_ang_vel,
        is_support=is_support,
        compensation_force=one("compensation_force", compensation_force),
        compensation_torque=one("compensation_torque", compensation_torque),
        mode=mode,
        point_offset=point_offset,
        support_contacts=support_contacts,
        rel_weight=rel_weight,
        sliding_speed=sliding_speed,
    )
    return ContactModelResult(
        r.points,
        r.normals,
        r.forces,
        r.lambdas,
        r.f_target[0],
        r.tau_target[0],
        r.f_res[0],
        r.tau_res[0],
        float(r.energy[0]),
        float(r.e_rel[0]),
    )


def surface_contact_model_batch(
    contact_env,
    points,
    normals,
    com,
    mass,
    inertia,
    lin_acc,
    ang_vel,
    ang_acc,
    gravity,
    *,
    mu: float,
    rel_vel=None,
    rel_ang_vel=None,
    is_support=None,
    compensation_force=None,
    compensation_torque=None,
    mode: str = "scm",
    point_offset: float = 0.0025,
    support_contacts: bool = True,
    rel_weight: float = 1.0,
    sliding_speed: float = 1e-3,
    qp_device: str = "host",
) -> BatchContactModelResult:
    """``surface_contact_model`` for B independent objects (one per environment) in one call.

    Contacts of all environments come as one flat list, like MuJoCo's contact array:
    contact_env (K,) int in [0, B) says whose each contact is (any order, any count per env,
    zero allowed); points, normals, rel_vel, rel_ang_vel (K, 3); is_support (K,). Per-environment
    inputs have a leading B: com, lin_acc, ang_vel, ang_acc, compensation_* (B, 3), mass (B,),
    inertia (B, 3, 3); gravity (3,) or (B, 3). mu is one value (the simulator's).

    The geometry (tangents, extended points, pyramids, wrench matrix, E_rel term) is built for all
    contacts at once with array operations; then each environment's 6-row QP is solved by the
    compiled NNLS (``hoic.sim.qp.solve_many``, one problem after another on the host), or with
    ``qp_device`` a torch device ("cuda:0", "cpu") by the same method batched over the
    environments (``hoic.sim.qp_torch``, for the GPU engine's thousands of worlds). benchmarks/qp.py
    measures both against a loop of single calls.
    """
    if mode not in MODES:
        raise ContactModelError(f"contact model: mode must be one of {MODES}, not {mode!r}")
    com = _check("com", com, (None, 3))
    B = len(com)
    mass = _check("mass", np.broadcast_to(np.asarray(mass, float), (B,)), (B,))
    _check_scalars(mu, mass)
    gravity = np.asarray(gravity, float)
    gravity = _check("gravity", np.broadcast_to(gravity, (B, 3)), (B, 3))
    f_t, tau_t = target_wrench(
        mass,
        _check("inertia", inertia, (B, 3, 3)),
        _check("lin_acc", lin_acc, (B, 3)),
        _check("ang_vel", ang_vel, (B, 3)),
        _check("ang_acc", ang_acc, (B, 3)),
        gravity,
    )
    z3 = np.zeros((0, 3))
    if mode == "none":
        f_c = _zeros_if_none("compensation_force", compensation_force, (B, 3))
        tau_c = _zeros_if_none("compensation_torque", compensation_torque, (B, 3))
        e = np.sum(f_c * f_c, axis=1) + np.sum(tau_c * tau_c, axis=1)
        return BatchContactModelResult(
            f_t,
            tau_t,
            f_c.copy(),
            tau_c.copy(),
            e,
            np.zeros(B),
            np.zeros(B, int),
            z3,
            z3,
            np.zeros(0, int),
            z3,
            np.zeros((0, 4)),
        )
    points = _check("points", points, (None, 3))
    K = len(points)
    env = np.asarray(contact_env).reshape(-1).astype(np.int64)
    if len(env) != K or (K and (env.min() < 0 or env.max() >= B)):
        raise ContactModelError(f"contact model: contact_env must be {K} indices in [0, {B})")
    normals = unit_normals(_check("normals", normals, (K, 3)))
    rv = None if rel_vel is None else _check("rel_vel", rel_vel, (K, 3))
    rw = None if rel_ang_vel is None else _check("rel_ang_vel", rel_ang_vel, (K, 3))
    keep = np.ones(K, bool)
    if is_support is not None and not support_contacts:
        keep = ~np.asarray(is_support, bool).reshape(K)
    order = np.flatnonzero(keep)[np.argsort(env[keep], kind="stable")]  # group contacts by env
    env, points, normals = env[order], points[order], normals[order]
    rv = None if rv is None else rv[order]
    rw = None if rw is None else rw[order]
    ext, J, q = qp_terms(
        points,
        normals,
        com[env],
        gravity[env],
        float(mu),
        rv,
        rw,
        mode,
        point_offset,
        rel_weight,
        sliding_speed,
    )
    per = 5 if mode == "scm" else 1
    counts = np.bincount(env, minlength=B) * per  # extended points per env
    b = np.concatenate([f_t, tau_t], axis=1)
    if qp_device == "host":
        sol = qp.solve_many(J, b, q, counts * 4)  # no contacts: the residual is the target
    else:
        from hoic.sim import qp_torch  # torch only where a device solver is asked for

        sol = qp_torch.solve_many(J, b, q, counts * 4, device=qp_device)
    res, energy, e_rel, lam = sol.residual, sol.energy, sol.e_rel, sol.lambdas
    forces = np.einsum("kpe,pe->pk", J[:3].reshape(3, -1, 4), lam.reshape(-1, 4))  # sum of edge forces
    return BatchContactModelResult(
        f_t,
        tau_t,
        res[:, :3],
        res[:, 3:],
        energy,
        e_rel,
        counts,
        ext,
        forces,
        np.repeat(env, per),
        np.repeat(normals, per, axis=0),
        lam.reshape(-1, 4),
    )


def phys_plausible(f_res, tau_res, mass, threshold: float = 0.01, moving=None, in_contact=None) -> np.ndarray:
    """The paper's per-frame physical plausibility (Sec. 4.2): (||f_res|| + ||tau_res||) / m < threshold.

    Args:
        f_res, tau_res: (..., 3) residuals from the QP on the final motion (no E_rel term).
        mass: object mass (kg), scalar or (...,).
        threshold: 0.01 in the paper (units of the ratio: m/s^2 mixed with N m / kg, as printed).
        moving, in_contact: optional (...,) bool. Frames with motion but no contact are
            implausible whatever the residual (a free-falling object has zero residual); the caller
            decides what counts as motion (e.g. COM speed above a threshold) and as contact.
    Returns: (...,) bool.
    """
    f = np.linalg.norm(np.asarray(f_res, float), axis=-1)
    t = np.linalg.norm(np.asarray(tau_res, float), axis=-1)
    ok = (f + t) / np.asarray(mass, float) < threshold
    if moving is not None and in_contact is not None:
        ok = ok & ~(np.asarray(moving, bool) & ~np.asarray(in_contact, bool))
    elif (moving is None) != (in_contact is None):
        raise ContactModelError("phys_plausible: pass both moving and in_contact, or neither")
    return ok
