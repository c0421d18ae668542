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
from functools import lru_cache

import numpy as np

from hoic.sim import qp

MODES = ("scm", "pcm", "none")
# a reference direction closer than ~0.06 deg to the normal is not used for the tangent basis
_REF_TOL = 1e-6
_SUM = np.add.reduce
_LEVI_CIVITA = np.zeros((3, 3, 3))
_LEVI_CIVITA[0, 1, 2] = _LEVI_CIVITA[1, 2, 0] = _LEVI_CIVITA[2, 0, 1] = 1.0
_LEVI_CIVITA[0, 2, 1] = _LEVI_CIVITA[2, 1, 0] = _LEVI_CIVITA[1, 0, 2] = -1.0


class ContactModelError(ValueError):
    """Bad input to the contact model (shape, non-finite value, zero normal)."""


@dataclass(frozen=True)
class ContactModelResult:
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


# ----------------------------------------------------------------------------------- geometry


def _check(name: str, x, shape: tuple) -> np.ndarray:
    """``x`` as a float array of ``shape`` (None = any length) with finite entries, or a clear error."""
    a = np.asarray(x, dtype=float)
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape, strict=True)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ContactModelError(f"contact model: {name} has shape {a.shape}, expected {want}")
    if not math.isfinite(_SUM(a.reshape(-1))):  # any NaN or inf makes the sum non-finite
        raise ContactModelError(f"contact model: {name} contains NaN or inf")
    return a


def _zeros_if_none(name: str, x, shape: tuple) -> np.ndarray:
    return np.zeros(shape) if x is None else _check(name, x, shape)


def unit_normals(normals: np.ndarray) -> np.ndarray:
    """(..., 3) -> unit vectors; a (near) zero normal is an error, not a NaN."""
    n = np.asarray(normals, float)
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    if np.any(length < 1e-9):
        raise ContactModelError("contact model: a contact normal has zero length")
    return n / length


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis, broadcasting; one einsum (np.cross costs ~6x more on small arrays)."""
    return np.einsum("ijk,...j,...k->...i", _LEVI_CIVITA, a, b)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _unit_tangent(n: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangential part of ``ref`` (3,) or (K, 3) at normals n (K, 3), and where it is defined."""
    u = ref - _dot(ref, n)[:, None] * n
    uu = _dot(u, u)[:, None]
    ok = uu > _REF_TOL * _dot(ref, ref)[..., None] + 1e-300
    return u / np.sqrt(np.where(ok, uu, 1.0)), ok


def tangent_basis(normals: np.ndarray, *references: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (..., 3) with (t1, t2, n) orthonormal and right-handed (t1 x t2 = n).

    t1 is the tangential part of the first reference direction (e.g. gravity, then the lever arm)
    that is not (nearly) parallel to n, which makes the pyramid and the extended points turn with
    the scene (a rotated scene gives the same residual). Where every reference is parallel to n
    (or none is given), t1 = n x e / |n x e| with e the coordinate axis least aligned with n, so
    |n x e| >= sqrt(2/3): no division by ~0 and no NaN for axis-aligned normals (a mistake of the
    public code).
    """
    n = np.asarray(normals, float)
    t1 = np.zeros_like(n)
    done = np.zeros(n.shape[:-1] + (1,), bool)
    for ref in references:
        cand, ok = _unit_tangent(n, np.asarray(ref, float))
        t1 = np.where(ok & ~done, cand, t1)
        done |= ok
        if done.all():
            break
    if not done.all():
        axis = np.argmin(np.abs(n), axis=-1)
        e = np.zeros_like(n)
        np.put_along_axis(e, axis[..., None], 1.0, axis=-1)
        cand = _cross(n, e)
        cand /= np.linalg.norm(cand, axis=-1, keepdims=True)
        t1 = np.where(done, t1, cand)
    return t1, _cross(n, t1)


def extended_contacts(
    points: np.ndarray,
    normals: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    mode: str = "scm",
    point_offset: float = 0.0025,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Extended contact points (Sec. 3.2): each contact -> itself + 4 points ``point_offset`` away
    along +t1, -t1, +t2, -t2 ("scm"), or itself alone ("pcm").

    Args: points, normals, t1, t2 (K, 3) (unit normals and their ``tangent_basis``).
    Returns points, normals, t1, t2 (P, 3) with P = 5 K or K; the 5 points of contact i are rows
    5 i .. 5 i + 4. (The readable definition; ``qp_terms`` builds the same thing faster.)
    """
    if mode == "pcm":
        return points, normals, t1, t2
    if mode != "scm":
        raise ContactModelError(f"contact model: extended points need mode scm or pcm, not {mode!r}")
    d = point_offset
    offsets = np.stack([np.zeros_like(t1), d * t1, -d * t1, d * t2, -d * t2], axis=1)  # (K, 5, 3)
    ext = (points[:, None, :] + offsets).reshape(-1, 3)
    rep = lambda a: np.repeat(a, 5, axis=0)  # noqa: E731
    return ext, rep(normals), rep(t1), rep(t2)


def friction_pyramid(normals: np.ndarray, t1: np.ndarray, t2: np.ndarray, mu: float) -> np.ndarray:
    """Edge matrices A_i (P, 3, 4): columns (n + mu t1, n - mu t1, n + mu t2, n - mu t2) / sqrt(1+mu^2),
    the unit edges of the 4-sided friction pyramid (Sec. 3.2, following Lynch & Park)."""
    s = 1.0 / np.sqrt(1.0 + mu * mu)
    n = normals[:, :, None]
    A = np.concatenate(
        [n + mu * t1[:, :, None], n - mu * t1[:, :, None], n + mu * t2[:, :, None], n - mu * t2[:, :, None]],
        axis=2,
    )
    return A * s


def inertia_world(rotation: np.ndarray, principal_inertia: np.ndarray) -> np.ndarray:
    """World-frame inertia about the COM, R diag(I) R^T, from MuJoCo's data.ximat (..., 3, 3)
    (the inertial frame's orientation) and model.body_inertia (..., 3)."""
    R = np.asarray(rotation, float)
    return np.einsum("...ij,...j,...kj->...ik", R, np.asarray(principal_inertia, float), R)


def target_wrench(
    mass, inertia: np.ndarray, lin_acc: np.ndarray, ang_vel: np.ndarray, ang_acc: np.ndarray, gravity
) -> tuple[np.ndarray, np.ndarray]:
    """Newton-Euler target (Eq. 11, 12): f_target = m vdot - m g, tau_target = I wdot + w x (I w).

    Works on single objects ((3,), (3, 3)) and batches ((B, 3), (B, 3, 3), mass (B,))."""
    m = np.asarray(mass, float)[..., None]
    f = m * (lin_acc - np.asarray(gravity, float))
    Iw = np.einsum("...ij,...j->...i", inertia, ang_vel)
    tau = np.einsum("...ij,...j->...i", inertia, ang_acc) + _cross(ang_vel, Iw)
    return f, tau


def relative_velocity(
    points: np.ndarray,
    com: np.ndarray,
    obj_lin_vel: np.ndarray,
    ang_vel: np.ndarray,
    other_point_vel: np.ndarray,
    other_ang_vel: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity of the object relative to the touching body at each contact point.

    Args:
        points (K, 3); com (3,); obj_lin_vel (3,) COM velocity; ang_vel (3,) object angular
        velocity (world); other_point_vel (K, 3) velocity of the hand (or table) material point
        at p_i; other_ang_vel (K, 3) that body's angular velocity (world).
    Returns: rel_vel (K, 3) = v_obj(p_i) - v_other(p_i), rel_ang_vel (K, 3) = w_obj - w_other.
    """
    v_obj = obj_lin_vel + _cross(ang_vel, points - com)
    return v_obj - other_point_vel, ang_vel - other_ang_vel


# ------------------------------------------------------------------------------ QP assembly


@lru_cache(maxsize=32)
def _coefficients(mode: str, mu: float, offset: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant tables that build every extended point's pyramid-edge wrench from 6 per-contact
    vectors V = (n, t1, t2, r x n, r x t1, r x t2), r = p - c (see ``qp_terms``).

    Extended point e has offset o_e in (0, +d t1, -d t1, +d t2, -d t2); edge k of the pyramid is
    s (n + sigma_k mu t_jk) with (sigma, t) = (+, t1), (-, t1), (+, t2), (-, t2), s = 1/sqrt(1+mu^2).
    Its torque (r + o_e) x edge uses t1 x n = -t2, t2 x n = t1, t2 x t1 = -n, t1 x t2 = n.
    Returns (wrench (2 * E * 4, 6): force rows then torque rows, offsets (E, 2) in (t1, t2),
    spin (E, 2): d (w . n) coefficients of the tangential velocity change at each point).
    """
    E = 5 if mode == "scm" else 1
    d = offset
    s = 1.0 / np.sqrt(1.0 + mu * mu)
    off = np.array([[0, 0], [d, 0], [-d, 0], [0, d], [0, -d]], float)[:E]
    # (r + o) x n, x t1, x t2 in the basis (n, t1, t2, rxn, rxt1, rxt2)
    cross_n = np.zeros((E, 6))
    cross_t = np.zeros((E, 2, 6))
    for e, (a, b) in enumerate(off):  # o = a t1 + b t2
        cross_n[e, 3] = 1.0
        cross_n[e, 2] -= a  # a t1 x n = -a t2
        cross_n[e, 1] += b  # b t2 x n = b t1
        cross_t[e, 0, 4] = 1.0
        cross_t[e, 0, 0] -= b  # b t2 x t1 = -b n
        cross_t[e, 1, 5] = 1.0
        cross_t[e, 1, 0] += a  # a t1 x t2 = a n
    force = np.zeros((E, 4, 6))
    torque = np.zeros((E, 4, 6))
    for k, (sign, j) in enumerate(((1.0, 0), (-1.0, 0), (1.0, 1), (-1.0, 1))):
        force[:, k, 0] = s
        force[:, k, 1 + j] = sign * mu * s
        torque[:, k] = s * (cross_n + sign * mu * cross_t[:, j])
    wrench = np.concatenate([force.reshape(E * 4, 6), torque.reshape(E * 4, 6)])
    # tangential velocity at o_e changes by w x o: t1 . (w x b t2) = -b w.n, t2 . (w x a t1) = a w.n
    spin = np.stack([-off[:, 1], off[:, 0]], axis=1)
    return wrench, off, spin


def qp_terms(
    points: np.ndarray,
    normals: np.ndarray,
    com: np.ndarray,
    gravity: np.ndarray,
    mu: float,
    rel_vel: np.ndarray | None,
    rel_ang_vel: np.ndarray | None,
    mode: str,
    point_offset: float,
    rel_weight: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The QP's data (Eq. 10-13) for K contacts: extended points (P, 3), J (6, 4 P), q (4 P,) | None.

    Column 4 e + k of J is the wrench (force; torque about the COM) of the unit pyramid edge k at
    extended point e, i.e. [A_e; [p_e - c]x A_e]; q is E_rel's linear term
    rel_weight (beta_e + A_e^T v_t,e) with v_t,e the tangential relative velocity at p_e.
    The same as composing ``tangent_basis``, ``extended_contacts`` and ``friction_pyramid`` (tested),
    written with a few whole-array operations because it runs every policy step.

    Args: points, normals (unit) (K, 3); com and gravity (3,) or one row per contact (K, 3)
    (batched call); rel_vel, rel_ang_vel (K, 3) or None; the rest as in the config.
    """
    K = len(points)
    E = 5 if mode == "scm" else 1
    wrench, off, spin = _coefficients(mode, float(mu), float(point_offset))
    r = points - com
    t1, t2 = tangent_basis(normals, -gravity, r)  # scene-fixed references: pyramids turn with it
    basis = np.empty((K, 6, 3))
    basis[:, 0], basis[:, 1], basis[:, 2] = normals, t1, t2
    basis[:, 3:] = _cross(r[:, None, :], basis[:, :3])
    cols = np.matmul(wrench, basis)  # (K, 2 E 4, 3)
    J = cols.reshape(K, 2, E * 4, 3).transpose(1, 3, 0, 2).reshape(6, K * E * 4)
    ext = (points[:, None, :] + np.matmul(off, basis[:, 1:3])).reshape(K * E, 3)
    q = None
    if rel_vel is not None and rel_weight != 0.0:
        c = np.einsum("kj,kij->ki", rel_vel, basis[:, 1:3])  # tangential components (K, 2)
        c = np.broadcast_to(c[:, None, :], (K, E, 2))
        if rel_ang_vel is not None:  # rigid-body transport of the velocity to the extended points
            c = c + _dot(rel_ang_vel, normals)[:, None, None] * spin
        s = float(mu) / np.sqrt(1.0 + float(mu) ** 2)
        Av = np.empty((K, E, 4))  # A_e^T v_t,e: the normal component of every edge drops out
        Av[..., 0], Av[..., 2] = s * c[..., 0], s * c[..., 1]
        Av[..., 1], Av[..., 3] = -Av[..., 0], -Av[..., 2]
        beta = np.max(np.abs(Av), axis=2, keepdims=True)  # ||A_e^T v||_inf
        q = (rel_weight * (beta + Av)).reshape(-1)  # >= 0: edges opposing the sliding are free
    return ext, J, q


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
) -> ContactModelResult:
    """Net contact forces that best explain the object's motion, and the residual (Sec. 3.2).

    Solves min E_force + E_torque + E_rel (Eq. 10-13) over the friction-pyramid multipliers of
    the extended contact points, exactly (``hoic.sim.qp.solve``). Shapes in the module docstring.
    Mode "none" (the w/o CM ablation) has no contact model: the residual is the compensation
    wrench itself, so r_phys then penalises the compensation magnitude.
    """
    if mode not in MODES:
        raise ContactModelError(f"contact model: mode must be one of {MODES}, not {mode!r}")
    com = _check("com", com, (3,))
    f_t, tau_t = target_wrench(
        float(mass),
        _check("inertia", inertia, (3, 3)),
        _check("lin_acc", lin_acc, (3,)),
        _check("ang_vel", ang_vel, (3,)),
        _check("ang_acc", ang_acc, (3,)),
        _check("gravity", gravity, (3,)),
    )
    if mode == "none":
        f_c = _zeros_if_none("compensation_force", compensation_force, (3,))
        tau_c = _zeros_if_none("compensation_torque", compensation_torque, (3,))
        e = float(f_c @ f_c + tau_c @ tau_c)
        z = np.zeros((0, 3))
        return ContactModelResult(z, z, z, np.zeros((0, 4)), f_t, tau_t, f_c.copy(), tau_c.copy(), e, 0.0)
    points = _check("points", points, (None, 3))
    K = len(points)
    normals = unit_normals(_check("normals", normals, (K, 3)))
    rv = None if rel_vel is None else _check("rel_vel", rel_vel, (K, 3))
    rw = None if rel_ang_vel is None else _check("rel_ang_vel", rel_ang_vel, (K, 3))
    if is_support is not None and not support_contacts:
        keep = ~np.asarray(is_support, bool).reshape(K)
        points, normals = points[keep], normals[keep]
        rv = None if rv is None else rv[keep]
        rw = None if rw is None else rw[keep]
    g = np.asarray(gravity, float)
    ext, J, q = qp_terms(points, normals, com, g, float(mu), rv, rw, mode, point_offset, rel_weight)
    ext_n = np.repeat(normals, 5 if mode == "scm" else 1, axis=0)
    b = np.concatenate([f_t, tau_t])
    sol = qp.solve(J, b, q)
    lam = sol.lambdas.reshape(-1, 4)
    forces = (J[:3].reshape(3, -1, 4) * lam[None]).sum(axis=2).T  # sum_k edge_k lambda_k  (P, 3)
    return ContactModelResult(
        ext, ext_n, forces, lam, f_t, tau_t, sol.residual[:3], sol.residual[3:], sol.energy, sol.e_rel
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
) -> BatchContactModelResult:
    """``surface_contact_model`` for B independent objects (one per environment) in one call.

    Contacts of all environments come as one flat list, like MuJoCo's contact array:
    contact_env (K,) int in [0, B) says whose each contact is (any order, any count per env,
    zero allowed); points, normals, rel_vel, rel_ang_vel (K, 3); is_support (K,). Per-environment
    inputs have a leading B: com, lin_acc, ang_vel, ang_acc, compensation_* (B, 3), mass (B,),
    inertia (B, 3, 3); gravity (3,) or (B, 3). mu is one value (the simulator's).

    The geometry (tangents, extended points, pyramids, wrench matrix, E_rel term) is built for all
    contacts at once with array operations; then each environment's 6-row QP is solved by the
    compiled NNLS (``hoic.sim.qp.solve``), which has no batched form. benchmarks/qp.py measures this
    against a loop of single calls.
    """
    if mode not in MODES:
        raise ContactModelError(f"contact model: mode must be one of {MODES}, not {mode!r}")
    com = _check("com", com, (None, 3))
    B = len(com)
    mass = _check("mass", np.broadcast_to(np.asarray(mass, float), (B,)), (B,))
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
            f_t, tau_t, f_c.copy(), tau_c.copy(), e, np.zeros(B), np.zeros(B, int), z3, z3, np.zeros(0, int)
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
        points, normals, com[env], gravity[env], float(mu), rv, rw, mode, point_offset, rel_weight
    )
    per = 5 if mode == "scm" else 1
    counts = np.bincount(env, minlength=B) * per  # extended points per env
    b = np.concatenate([f_t, tau_t], axis=1)
    sol = qp.solve_many(J, b, q, counts * 4)  # no contacts: the residual is the target
    res, energy, e_rel, lam = sol.residual, sol.energy, sol.e_rel, sol.lambdas
    forces = (J[:3].reshape(3, -1, 4) * lam.reshape(1, -1, 4)).sum(axis=2).T
    return BatchContactModelResult(
        f_t, tau_t, res[:, :3], res[:, 3:], energy, e_rel, counts, ext, forces, np.repeat(env, per)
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
