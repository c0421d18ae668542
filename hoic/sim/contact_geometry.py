"""Geometry of the surface contact model (paper Sec. 3.2): tangent frames, extended contact
points, friction pyramids, the Newton-Euler target wrench and the QP's matrices.

Pure array functions, world frame. ``hoic.sim.contact_model`` is the interface that uses them;
``pyramid_tangents``, ``extended_contacts`` and ``friction_pyramid`` are the readable
definitions; ``qp_terms`` builds the same matrices in one compiled loop over the contacts (tested
equal) because it runs every policy step.
"""

from __future__ import annotations

from functools import lru_cache

import numba
import numpy as np

from hoic.geometry import cross

# a reference direction closer than ~0.06 deg to the normal is not used for the tangent basis
_REF_TOL = 1e-6


class ContactModelError(ValueError):
    """Bad input to the contact model (shape, non-finite value, zero normal)."""


def unit_normals(normals: np.ndarray) -> np.ndarray:
    """(..., 3) -> unit vectors; a (near) zero normal is an error, not a NaN."""
    n = np.asarray(normals, float)
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    if np.any(length < 1e-9):
        raise ContactModelError("contact model: a contact normal has zero length")
    return n / length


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
        cand = cross(n, e)
        cand /= np.linalg.norm(cand, axis=-1, keepdims=True)
        t1 = np.where(done, t1, cand)
    return t1, cross(n, t1)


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
    tau = np.einsum("...ij,...j->...i", inertia, ang_acc) + cross(ang_vel, Iw)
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
    v_obj = obj_lin_vel + cross(ang_vel, points - com)
    return v_obj - other_point_vel, ang_vel - other_ang_vel


def pyramid_tangents(
    normals: np.ndarray,
    lever: np.ndarray,
    gravity: np.ndarray,
    rel_vel: np.ndarray | None = None,
    sliding_speed: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray]:
    """The tangent frame (t1, t2) of each contact's pyramid and extended points.

    A sliding contact (tangential relative speed > ``sliding_speed``, m/s) gets t1 along its
    sliding, so that Coulomb friction mu N straight against the sliding is one pyramid edge: the
    4-edge pyramid is inscribed in the cone and would otherwise cut it by up to 1/sqrt(2) in that
    direction, penalising physically right sliding. Otherwise t1 follows "up" (-g), then the lever
    arm ``lever`` = p - c, then a coordinate axis (``tangent_basis``). All but the last turn with the
    scene, so a rigidly moved scene gives the same residual.
    """
    refs = [-np.asarray(gravity, float), lever]
    if rel_vel is not None:
        vt = rel_vel - _dot(rel_vel, normals)[:, None] * normals
        sliding = _dot(vt, vt) > sliding_speed * sliding_speed
        refs.insert(0, vt * sliding[:, None])  # zero rows: not sliding, use the next reference
    return tangent_basis(normals, *refs)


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
    sliding_speed: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The QP's data (Eq. 10-13) for K contacts: extended points (P, 3), J (6, 4 P), q (4 P,) | None.

    Column 4 e + k of J is the wrench (force; torque about the COM) of the unit pyramid edge k at
    extended point e, i.e. [A_e; [p_e - c]x A_e]; q is E_rel's linear term
    rel_weight (beta_e + A_e^T v_t,e) with v_t,e the tangential relative velocity at p_e.
    The same as composing ``pyramid_tangents``, ``extended_contacts`` and ``friction_pyramid`` (tested),
    built contact by contact in one compiled loop (``_qp_terms``) because it runs every policy step.

    Args: points, normals (unit) (K, 3); com and gravity (3,) or one row per contact (K, 3)
    (batched call); rel_vel, rel_ang_vel (K, 3) or None; the rest as in the config.
    """
    K = len(points)
    E = 5 if mode == "scm" else 1
    wrench, off, spin = _coefficients(mode, float(mu), float(point_offset))
    f = np.ascontiguousarray
    com = f(np.broadcast_to(np.asarray(com, float), (K, 3)))
    gravity = f(np.broadcast_to(np.asarray(gravity, float), (K, 3)))
    has_v, has_w = rel_vel is not None, rel_ang_vel is not None
    want_q = has_v and rel_weight != 0.0
    z = np.zeros((K, 3))
    ext, J, q = np.empty((K * E, 3)), np.empty((6, K * E * 4)), np.empty(K * E * 4 if want_q else 0)
    _qp_terms(f(points, float), f(normals, float), com, gravity, float(mu),
              f(rel_vel, float) if has_v else z, f(rel_ang_vel, float) if has_w else z, has_v, has_w, want_q,
              float(rel_weight), float(sliding_speed), wrench, off, spin, _REF_TOL, ext, J, q)  # fmt: skip
    return ext, J, (q if want_q else None)


@numba.njit(cache=True)
def _unit_tangent_into(n, ref, t, tol) -> bool:
    """t = the unit tangential part of ``ref`` at the unit normal n (``_unit_tangent``); False
    (t untouched) where ref is (nearly) parallel to n or zero."""
    rn = ref[0] * n[0] + ref[1] * n[1] + ref[2] * n[2]
    u0, u1, u2 = ref[0] - rn * n[0], ref[1] - rn * n[1], ref[2] - rn * n[2]
    uu = u0 * u0 + u1 * u1 + u2 * u2
    if not uu > tol * (ref[0] * ref[0] + ref[1] * ref[1] + ref[2] * ref[2]) + 1e-300:
        return False
    inv = 1.0 / np.sqrt(uu)
    t[0], t[1], t[2] = u0 * inv, u1 * inv, u2 * inv
    return True


@numba.njit(cache=True)
def _cross_into(a, b, out) -> None:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


# Why compiled: the QP's matrices are built every policy step for tens of envs' contacts; as
# whole-array numpy operations their fixed cost per call was a tenth of the env's Python time.
# The same construction as ``pyramid_tangents`` + ``extended_contacts`` + ``friction_pyramid``
# (tested equal), contact by contact.
@numba.njit(cache=True)
def _qp_terms(points, normals, com, gravity, mu, rel_vel, rel_ang_vel, has_v, has_w, want_q, rel_weight,
              sliding_speed, wrench, off, spin, ref_tol, ext, J, q) -> None:  # fmt: skip
    K = points.shape[0]
    E = off.shape[0]
    cols = wrench.shape[0] // 2  # E * 4 edge columns per contact
    basis = np.empty((6, 3))
    ref = np.empty(3)
    t1 = np.empty(3)
    s = mu / np.sqrt(1.0 + mu * mu)
    for k in range(K):
        n = normals[k]
        r = points[k] - com[k]
        found = False
        if has_v:  # a sliding contact's t1 follows its sliding
            v = rel_vel[k]
            vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2]
            for m in range(3):
                ref[m] = v[m] - vn * n[m]
            if ref[0] * ref[0] + ref[1] * ref[1] + ref[2] * ref[2] > sliding_speed * sliding_speed:
                found = _unit_tangent_into(n, ref, t1, ref_tol)
        if not found:  # then "up"
            for m in range(3):
                ref[m] = -gravity[k, m]
            found = _unit_tangent_into(n, ref, t1, ref_tol)
        if not found:  # then the lever arm
            found = _unit_tangent_into(n, r, t1, ref_tol)
        if not found:  # then the coordinate axis least aligned with n
            a = 0
            for m in range(1, 3):
                if abs(n[m]) < abs(n[a]):
                    a = m
            for m in range(3):
                ref[m] = 1.0 if m == a else 0.0
            _cross_into(n, ref, t1)
            inv = 1.0 / np.sqrt(t1[0] * t1[0] + t1[1] * t1[1] + t1[2] * t1[2])
            for m in range(3):
                t1[m] *= inv
        for m in range(3):
            basis[0, m] = n[m]
            basis[1, m] = t1[m]
        _cross_into(n, t1, basis[2])
        for i in range(3):
            _cross_into(r, basis[i], basis[3 + i])
        # J column (k E 4 + j): force rows = wrench[j] @ basis, torque rows = wrench[cols + j] @ basis
        for j in range(cols):
            c = k * cols + j
            for m in range(3):
                fs, ts = 0.0, 0.0
                for i in range(6):
                    fs += wrench[j, i] * basis[i, m]
                    ts += wrench[cols + j, i] * basis[i, m]
                J[m, c] = fs
                J[3 + m, c] = ts
        for e in range(E):
            for m in range(3):
                ext[k * E + e, m] = points[k, m] + off[e, 0] * basis[1, m] + off[e, 1] * basis[2, m]
        if want_q:
            v = rel_vel[k]
            c1 = v[0] * basis[1, 0] + v[1] * basis[1, 1] + v[2] * basis[1, 2]
            c2 = v[0] * basis[2, 0] + v[1] * basis[2, 1] + v[2] * basis[2, 2]
            wn = 0.0
            if has_w:
                w = rel_ang_vel[k]
                wn = w[0] * n[0] + w[1] * n[1] + w[2] * n[2]
            for e in range(E):
                a1 = s * (c1 + wn * spin[e, 0])
                a2 = s * (c2 + wn * spin[e, 1])
                beta = max(abs(a1), abs(a2))  # ||A_e^T v||_inf: the edges opposing sliding are free
                o = (k * E + e) * 4
                q[o] = rel_weight * (beta + a1)
                q[o + 1] = rel_weight * (beta - a1)
                q[o + 2] = rel_weight * (beta + a2)
                q[o + 3] = rel_weight * (beta - a2)
