"""Rotation and rigid-transform helpers shared by every stage.

Conventions (one for the whole project):
  * quaternions are (w, x, y, z), unit norm, as MuJoCo stores them;
  * a pose is (..., 7) = position (3, metres) + quaternion (4);
  * rotation vectors are axis * angle (radians);
  * angular velocities are in the world frame unless a name says ``_body``.

Thin wrappers over ``scipy.spatial.transform.Rotation`` (which is (x, y, z, w)) so that the
quaternion order is converted in exactly one place.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "quat_to_mat",
    "mat_to_quat",
    "rotvec_to_mat",
    "mat_to_rotvec",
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
    "angular_velocity_world",
]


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
    """(..., 4) wxyz -> (..., 3, 3)."""
    return _apply(lambda f: Rotation.from_quat(_xyzw(f)).as_matrix(), q, 1)


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 4) wxyz with w >= 0."""

    def f(m):
        q = _wxyz(Rotation.from_matrix(m).as_quat())
        return q * np.where(q[:, :1] < 0, -1.0, 1.0)

    return _apply(f, R, 2)


def rotvec_to_mat(r: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 3, 3)."""
    return _apply(lambda f: Rotation.from_rotvec(f).as_matrix(), r, 1)


def mat_to_rotvec(R: np.ndarray) -> np.ndarray:
    return _apply(lambda f: Rotation.from_matrix(f).as_rotvec(), R, 2)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    return _apply(lambda f: Rotation.from_quat(_xyzw(f)).as_rotvec(), q, 1)


def rotvec_to_quat(r: np.ndarray) -> np.ndarray:
    def f(v):
        q = _wxyz(Rotation.from_rotvec(v).as_quat())
        return q * np.where(q[:, :1] < 0, -1.0, 1.0)

    return _apply(f, r, 1)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b, broadcasting, wxyz."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) of a^-1 b; sign-invariant in both quaternions."""
    d = np.abs(np.sum(np.asarray(a, float) * np.asarray(b, float), axis=-1))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


def rot_angle_between(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) of Ra^T Rb for (..., 3, 3) matrices (the paper's R (-) R~)."""
    tr = np.einsum("...ji,...ji->...", Ra, Rb)
    return np.arccos(np.clip((tr - 1.0) * 0.5, -1.0, 1.0))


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
    (one of the public implementation's mistakes, ../shared/METHOD.md).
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
