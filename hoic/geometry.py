"""Rotation and rigid-transform helpers shared by every stage.

Conventions (one for the whole project):
  * quaternions are (w, x, y, z), unit norm, as MuJoCo stores them;
  * a pose is (..., 7) = position (3, metres) + quaternion (4);
  * rotation vectors are axis * angle (radians);
  * angular velocities are in the world frame unless a name says ``_body``.

Matrix -> quaternion / rotation vector go through ``scipy.spatial.transform.Rotation`` (which is
(x, y, z, w)), so that the quaternion order is converted in exactly one place. The four maps the
simulator and the rewards call per step (quaternion / rotation vector -> matrix, and between each
other) are written out in closed form: scipy's per-call overhead (array-API promotion) cost more
than the arithmetic for the small batches of a policy step (22 % of a streaming refinement step).
Tests check them against scipy.
"""

from __future__ import annotations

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

_LEVI_CIVITA = np.zeros((3, 3, 3))
_LEVI_CIVITA[0, 1, 2] = _LEVI_CIVITA[1, 2, 0] = _LEVI_CIVITA[2, 0, 1] = 1.0
_LEVI_CIVITA[0, 2, 1] = _LEVI_CIVITA[2, 1, 0] = _LEVI_CIVITA[1, 0, 2] = -1.0


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis, broadcasting; one einsum (np.cross costs several times more on
    the small arrays of a policy step)."""
    return np.einsum("ijk,...j,...k->...i", _LEVI_CIVITA, a, b)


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


def _angle_coeffs(r: np.ndarray):
    """|r| and the Rodrigues coefficients sin(t)/t, (1 - cos t)/t^2, sin(t/2)/t (series near 0)."""
    t2 = np.sum(r * r, axis=-1)
    t = np.sqrt(t2)
    small = t < 1e-4
    ts = np.where(small, 1.0, t)
    a = np.where(small, 1.0 - t2 / 6.0, np.sin(ts) / ts)
    b = np.where(small, 0.5 - t2 / 24.0, (1.0 - np.cos(ts)) / (ts * ts))
    h = np.where(small, 0.5 - t2 / 48.0, np.sin(0.5 * ts) / ts)
    return t, a, b, h


def rotvec_to_mat(r: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 3, 3) (Rodrigues: (1 - b t^2) I + b r r^T + a [r]x)."""
    r = np.asarray(r, float)
    t, a, b, _ = _angle_coeffs(r)
    R = b[..., None, None] * (r[..., :, None] * r[..., None, :])
    d = 1.0 - b * t * t
    ax, ay, az = a * r[..., 0], a * r[..., 1], a * r[..., 2]
    R[..., 0, 0] += d
    R[..., 1, 1] += d
    R[..., 2, 2] += d
    R[..., 0, 1] -= az
    R[..., 1, 0] += az
    R[..., 0, 2] += ay
    R[..., 2, 0] -= ay
    R[..., 1, 2] -= ax
    R[..., 2, 1] += ax
    return R


def rotvec_apply(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(r) v for (..., 3) rotation vectors r and vectors v, broadcasting (Rodrigues without the
    matrix: v + a r x v + b r x (r x v)); R(r)^T v is ``rotvec_apply(-r, v)``."""
    r, v = np.asarray(r, float), np.asarray(v, float)
    _, a, b, _ = _angle_coeffs(r)
    rv = cross(r, v)
    return v + a[..., None] * rv + b[..., None] * cross(r, rv)


def mat_to_rotvec(R: np.ndarray) -> np.ndarray:
    return _apply(lambda f: Rotation.from_matrix(f).as_rotvec(), R, 2)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz (any norm) -> (..., 3) axis-angle with angle in [0, pi]."""
    q = np.asarray(q, float)
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    w, v = q[..., 0], q[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    small = n < 1e-9 * np.maximum(np.abs(w), 1e-300)
    scale = np.where(small, 2.0 / np.where(small, w, 1.0), 2.0 * np.arctan2(n, w) / np.where(small, 1.0, n))
    return v * scale[..., None]


def rotvec_to_quat(r: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 4) unit wxyz with w >= 0."""
    r = np.asarray(r, float)
    t, _, _, h = _angle_coeffs(r)
    q = np.concatenate([np.cos(0.5 * t)[..., None], r * h[..., None]], axis=-1)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b, broadcasting, wxyz."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def quat_conj(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_angle_between(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) of qa^-1 qb for (..., 4) wxyz quaternions; sign-invariant in
    both, by atan2 of the relative rotation's vector and scalar parts (exact near 0, where
    2 arccos |qa . qb| loses half its digits)."""
    qa, qb = np.asarray(qa, float), np.asarray(qb, float)
    w = np.sum(qa * qb, axis=-1)
    v = qa[..., :1] * qb[..., 1:] - qb[..., :1] * qa[..., 1:] - cross(qa[..., 1:], qb[..., 1:])
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=-1), np.abs(w))


def rot_angle_between(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, [0, pi]) of Ra^T Rb for (..., 3, 3) matrices (broadcasting; the
    paper's R (-) R~), by atan2 of its sine and cosine: exact to ~1e-16 near 0, where
    arccos((tr - 1) / 2) loses 8 digits (1e-8 rad for R = R)."""
    Ra, Rb = np.asarray(Ra, float), np.asarray(Rb, float)
    shape = np.broadcast_shapes(Ra.shape, Rb.shape)
    flat = lambda R: np.ascontiguousarray(np.broadcast_to(R, shape)).reshape(-1, 3, 3)  # noqa: E731
    out = np.empty(int(np.prod(shape[:-2], dtype=np.int64)))
    _rot_angles(flat(Ra), flat(Rb), out)
    return out.reshape(shape[:-2])


# Why compiled: the mimic reward compares 16 bone rotations of every env at every policy step;
# numpy's batched 3 x 3 products and a dozen strided slices cost several times the arithmetic.
@numba.njit(cache=True)
def _rot_angles(Ra, Rb, out):
    """out[i] = angle of Ra[i]^T Rb[i]: cosine from the trace of Ra^T Rb = sum(Ra * Rb), sine from
    half the norm of its skew part, whose entries are sums over rows l of Ra[l] x Rb[l]."""
    for i in range(Ra.shape[0]):
        tr, x, y, z = 0.0, 0.0, 0.0, 0.0
        for r in range(3):
            a0, a1, a2 = Ra[i, r, 0], Ra[i, r, 1], Ra[i, r, 2]
            b0, b1, b2 = Rb[i, r, 0], Rb[i, r, 1], Rb[i, r, 2]
            tr += a0 * b0 + a1 * b1 + a2 * b2
            x += a1 * b2 - a2 * b1
            y += a2 * b0 - a0 * b2
            z += a0 * b1 - a1 * b0
        out[i] = np.arctan2(0.5 * np.sqrt(x * x + y * y + z * z), 0.5 * (tr - 1.0))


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
