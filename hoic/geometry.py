"""Rotation and rigid-transform helpers shared by every stage.

Conventions (one for the whole project):
  * quaternions are (w, x, y, z), unit norm, as MuJoCo stores them;
  * a pose is (..., 7) = position (3, metres) + quaternion (4);
  * rotation vectors are axis * angle (radians);
  * angular velocities are in the world frame unless a name says ``_body``.

Matrix -> quaternion / rotation vector go through ``scipy.spatial.transform.Rotation`` (which is
(x, y, z, w)), so that the quaternion order is converted in exactly one place. The maps the
simulator and the rewards call per step (quaternion / rotation vector -> matrix, between each
other, products and angles) are written out in closed form, as compiled loops: scipy's and
numpy's fixed cost per call was more than the arithmetic for the small batches of a policy step.
Tests check them against scipy.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "quat_to_mat",
    "mat_to_quat",
    "rotvec_to_mat",
    "mat_to_rotvec",
    "rotvec_apply",
    "quat_to_rotvec",
    "rotvec_to_quat",
    "quat_mul",
    "quat_conj",
    "quat_angle_between",
    "rot_angle_between",
    "pose_to_mat",
    "mat_to_pose",
    "transform_points",
    "skew",
    "cross",
    "angular_velocity_world",
]


# Why compiled: the per-step maps below (cross product, quaternion and rotation-vector algebra,
# rotation angles) run on a few hundred 3- or 4-vectors per policy step, where numpy's fixed
# cost per operation was many times the arithmetic. Each is one compiled loop over the rows of
# its broadcast, flattened inputs (``_map``); the loop bodies are the scalar maps ``*_1``, which
# compiled callers (the rewards) use directly. Plain cached njit loops, not numba gufuncs, whose
# on-disk cache crashed on non-contiguous inputs (numba issue 10128).
def _map(name: str, kernel, core_out: tuple, *args) -> np.ndarray:
    """``kernel(*flat_inputs, out)`` over the broadcast leading axes of ``args`` = (array, core
    shape) pairs; returns (lead + core_out), a NumPy scalar where both are empty."""
    arrays, leads = [], []
    for x, core in args:
        x = np.asarray(x, float)
        k = x.ndim - len(core)
        if k < 0 or x.shape[k:] != core:
            raise ValueError(f"{name}: expected shape (..., {', '.join(map(str, core))}), got {x.shape}")
        arrays.append(x)
        leads.append(x.shape[:k])
    lead = leads[0] if all(s == leads[0] for s in leads) else np.broadcast_shapes(*leads)
    n = math.prod(lead)
    flat = [
        np.ascontiguousarray(x if s == lead else np.broadcast_to(x, lead + core)).reshape((n,) + core)
        for x, s, (_, core) in zip(arrays, leads, args, strict=True)
    ]
    out = np.empty((n,) + core_out)
    kernel(*flat, out)
    out = out.reshape(lead + core_out)
    return out if out.ndim else out[()]


@numba.njit(cache=True)
def cross_1(a, b, out):
    """a x b of single 3-vectors into ``out``, for compiled callers (numpy's formula)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@numba.njit(cache=True)
def _cross_n(a, b, out):
    for i in range(out.shape[0]):
        cross_1(a[i], b[i], out[i])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (size 3), broadcasting."""
    return _map("cross", _cross_n, (3,), (a, (3,)), (b, (3,)))


def _xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def _wxyz(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def _apply(fn, x: np.ndarray, n_in: int) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    lead = x.shape[: x.ndim - n_in]
    flat = x.reshape((-1,) + x.shape[x.ndim - n_in :])
    out = fn(flat)
    return out.reshape(lead + out.shape[1:])


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz (any norm) -> (..., 3, 3)."""
    q = np.asarray(q, float)
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    xx, yy, zz, xy, xz, yz, wx, wy, wz = x * x, y * y, z * z, x * y, x * z, y * z, w * x, w * y, w * z
    return np.stack(
        [
            np.stack([1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)], -1),
            np.stack([2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)], -1),
            np.stack([2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)], -1),
        ],
        axis=-2,
    )


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 4) wxyz with w >= 0."""

    def f(m):
        q = _wxyz(Rotation.from_matrix(m).as_quat())
        return q * np.where(q[:, :1] < 0, -1.0, 1.0)

    return _apply(f, R, 2)


@numba.njit(cache=True)
def _angle_coeffs(r):
    """|r| and the Rodrigues coefficients sin(t)/t, (1 - cos t)/t^2, sin(t/2)/t (series near 0)."""
    t2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    t = np.sqrt(t2)
    if t < 1e-4:
        return t, 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 0.5 - t2 / 48.0
    return t, np.sin(t) / t, (1.0 - np.cos(t)) / (t * t), np.sin(0.5 * t) / t


@numba.njit(cache=True)
def _rotvec_to_mat_1(r, R):
    t, a, b, _ = _angle_coeffs(r)
    d = 1.0 - b * t * t
    for i in range(3):
        for j in range(3):
            R[i, j] = b * (r[i] * r[j])  # the order numpy took: identical bits
        R[i, i] += d
    R[0, 1] -= a * r[2]
    R[1, 0] += a * r[2]
    R[0, 2] += a * r[1]
    R[2, 0] -= a * r[1]
    R[1, 2] -= a * r[0]
    R[2, 1] += a * r[0]


@numba.njit(cache=True)
def _rotvec_to_mat_n(r, out):
    for i in range(out.shape[0]):
        _rotvec_to_mat_1(r[i], out[i])


def rotvec_to_mat(r: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 3, 3) (Rodrigues: (1 - b t^2) I + b r r^T + a [r]x)."""
    return _map("rotvec_to_mat", _rotvec_to_mat_n, (3, 3), (r, (3,)))


@numba.njit(cache=True)
def _rotvec_apply_1(r, v, out):
    _, a, b, _ = _angle_coeffs(r)
    rv0, rv1, rv2 = r[1] * v[2] - r[2] * v[1], r[2] * v[0] - r[0] * v[2], r[0] * v[1] - r[1] * v[0]
    out[0] = v[0] + a * rv0 + b * (r[1] * rv2 - r[2] * rv1)
    out[1] = v[1] + a * rv1 + b * (r[2] * rv0 - r[0] * rv2)
    out[2] = v[2] + a * rv2 + b * (r[0] * rv1 - r[1] * rv0)


@numba.njit(cache=True)
def _rotvec_apply_n(r, v, out):
    for i in range(out.shape[0]):
        _rotvec_apply_1(r[i], v[i], out[i])


def rotvec_apply(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(r) v for (..., 3) rotation vectors r and vectors v, broadcasting (Rodrigues without the
    matrix: v + a r x v + b r x (r x v)); R(r)^T v is ``rotvec_apply(-r, v)``."""
    return _map("rotvec_apply", _rotvec_apply_n, (3,), (r, (3,)), (v, (3,)))


def mat_to_rotvec(R: np.ndarray) -> np.ndarray:
    return _apply(lambda f: Rotation.from_matrix(f).as_rotvec(), R, 2)


@numba.njit(cache=True)
def _quat_to_rotvec_1(q, r):
    s = -1.0 if q[0] < 0 else 1.0
    w = s * q[0]
    n = np.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if n < 1e-9 * max(abs(w), 1e-300):
        scale = 2.0 / w
    else:
        scale = 2.0 * np.arctan2(n, w) / n
    for i in range(3):
        r[i] = s * q[i + 1] * scale


@numba.njit(cache=True)
def _quat_to_rotvec_n(q, out):
    for i in range(out.shape[0]):
        _quat_to_rotvec_1(q[i], out[i])


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz (any norm) -> (..., 3) axis-angle with angle in [0, pi]."""
    return _map("quat_to_rotvec", _quat_to_rotvec_n, (3,), (q, (4,)))


@numba.njit(cache=True)
def _rotvec_to_quat_1(r, q):
    t, _, _, h = _angle_coeffs(r)
    w = np.cos(0.5 * t)
    s = -1.0 if w < 0 else 1.0
    q[0] = s * w
    for i in range(3):
        q[i + 1] = s * r[i] * h


@numba.njit(cache=True)
def _rotvec_to_quat_n(r, out):
    for i in range(out.shape[0]):
        _rotvec_to_quat_1(r[i], out[i])


def rotvec_to_quat(r: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 4) unit wxyz with w >= 0."""
    return _map("rotvec_to_quat", _rotvec_to_quat_n, (4,), (r, (3,)))


@numba.njit(cache=True)
def _quat_mul_1(a, b, out):
    aw, ax, ay, az = a[0], a[1], a[2], a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    out[0] = aw * bw - ax * bx - ay * by - az * bz
    out[1] = aw * bx + ax * bw + ay * bz - az * by
    out[2] = aw * by - ax * bz + ay * bw + az * bx
    out[3] = aw * bz + ax * by - ay * bx + az * bw


@numba.njit(cache=True)
def _quat_mul_n(a, b, out):
    for i in range(out.shape[0]):
        _quat_mul_1(a[i], b[i], out[i])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b, broadcasting, wxyz."""
    return _map("quat_mul", _quat_mul_n, (4,), (a, (4,)), (b, (4,)))


def quat_conj(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


@numba.njit(cache=True)
def quat_angle_1(qa, qb) -> float:
    """``quat_angle_between`` of two single quaternions (4,), for compiled callers."""
    w = qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3]
    # vector part of qa^-1 qb: qa_w qb_v - qb_w qa_v - qa_v x qb_v
    x = qa[0] * qb[1] - qb[0] * qa[1] - (qa[2] * qb[3] - qa[3] * qb[2])
    y = qa[0] * qb[2] - qb[0] * qa[2] - (qa[3] * qb[1] - qa[1] * qb[3])
    z = qa[0] * qb[3] - qb[0] * qa[3] - (qa[1] * qb[2] - qa[2] * qb[1])
    return 2.0 * np.arctan2(np.sqrt(x * x + y * y + z * z), abs(w))


@numba.njit(cache=True)
def _quat_angle_n(qa, qb, out):
    for i in range(out.shape[0]):
        out[i] = quat_angle_1(qa[i], qb[i])


def quat_angle_between(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) of qa^-1 qb for (..., 4) wxyz quaternions; sign-invariant in
    both, by atan2 of the relative rotation's vector and scalar parts (exact near 0, where
    2 arccos |qa . qb| loses half its digits)."""
    return _map("quat_angle_between", _quat_angle_n, (), (qa, (4,)), (qb, (4,)))


@numba.njit(cache=True)
def rot_angle_1(Ra, Rb) -> float:
    """``rot_angle_between`` of two single (3, 3) matrices, for compiled callers: the cosine from
    the trace of Ra^T Rb = sum(Ra * Rb), the sine from half the norm of its skew part, whose
    entries are sums over rows l of Ra[l] x Rb[l]."""
    tr, x, y, z = 0.0, 0.0, 0.0, 0.0
    for r in range(3):
        a0, a1, a2 = Ra[r, 0], Ra[r, 1], Ra[r, 2]
        b0, b1, b2 = Rb[r, 0], Rb[r, 1], Rb[r, 2]
        tr += a0 * b0 + a1 * b1 + a2 * b2
        x += a1 * b2 - a2 * b1
        y += a2 * b0 - a0 * b2
        z += a0 * b1 - a1 * b0
    return np.arctan2(0.5 * np.sqrt(x * x + y * y + z * z), 0.5 * (tr - 1.0))


@numba.njit(cache=True)
def _rot_angle_n(Ra, Rb, out):
    for i in range(out.shape[0]):
        out[i] = rot_angle_1(Ra[i], Rb[i])


def rot_angle_between(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, [0, pi]) of Ra^T Rb for (..., 3, 3) matrices (broadcasting; the
    paper's R (-) R~), by atan2 of its sine and cosine: exact to ~1e-16 near 0, where
    arccos((tr - 1) / 2) loses 8 digits (1e-8 rad for R = R)."""
    return _map("rot_angle_between", _rot_angle_n, (), (Ra, (3, 3)), (Rb, (3, 3)))


def pose_to_mat(pose: np.ndarray) -> np.ndarray:
    """(..., 7) pos + wxyz -> (..., 4, 4) homogeneous transform."""
    pose = np.asarray(pose, float)
    T = np.zeros(pose.shape[:-1] + (4, 4))
    T[..., :3, :3] = quat_to_mat(pose[..., 3:7])
    T[..., :3, 3] = pose[..., :3]
    T[..., 3, 3] = 1.0
    return T


def mat_to_pose(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, float)
    return np.concatenate([T[..., :3, 3], mat_to_quat(T[..., :3, :3])], axis=-1)


def transform_points(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Apply a (4, 4) transform to (..., 3) points."""
    T = np.asarray(T, float)
    return np.asarray(p, float) @ T[:3, :3].T + T[:3, 3]


def plane_in_frame(plane: np.ndarray, a_from_b: np.ndarray) -> np.ndarray:
    """A plane n . x + d = 0 of frame a, (4,), expressed in frame b (``a_from_b`` (4, 4))."""
    n, d = np.asarray(plane[:3], float), float(plane[3])
    R, t = np.asarray(a_from_b)[:3, :3], np.asarray(a_from_b)[:3, 3]
    return np.append(R.T @ n, n @ t + d)


def project_to_plane(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Points (N, 3) moved along the unit normal onto the plane n . x + d = 0, (4,)."""
    n = np.asarray(plane[:3], float)
    p = np.asarray(points, float)
    return p - np.outer(p @ n + float(plane[3]), n)


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) cross-product matrix [v]x."""
    v = np.asarray(v, float)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], axis=-2
    )


def angular_velocity_world(quats: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity (T, 3) from a quaternion sequence (T, 4) by central differences.

    Uses the relative rotation q_{t+1} q_{t-1}^-1 (world frame), never differences of Euler angles
    (the paper's public implementation used Euler-angle rates as angular velocity).
    """
    q = np.asarray(quats, float)
    if len(q) < 2:
        return np.zeros((len(q), 3))
    nxt = np.concatenate([q[1:], q[-1:]])
    prv = np.concatenate([q[:1], q[:-1]])
    span = np.full(len(q), 2.0 * dt)
    span[0] = span[-1] = dt
    rel = quat_mul(nxt, quat_conj(prv))
    return quat_to_rotvec(rel) / span[:, None]
