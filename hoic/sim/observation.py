"""Policy state s_t (Eq. 2) and the action -> PD target / compensation wrench map (Eq. 3), as
pure batched array functions.

State (Sec. 3.1, "transform all the components ... to the current hand root coordinate"):
everything is expressed in the current hand-root (palm) frame R_t, p_t, the root translation is
left out, and rotations use the continuous 6-D representation (first two matrix columns, Zhou et
al. 2019). The root rotation itself is the one absolute quantity; by default
(``root_rotation="gravity"``) only its heading-free part enters, the gravity direction in the
root frame, so the state is invariant to turning the scene about the vertical axis as the
physics is (gravity and the table are); ``"world_6d"`` gives the public code's 6-D world root
rotation instead. For N future reference frames i = 1..N (``observation_size`` adds them up):

    root rotation            3 (gravity) or 6 (world_6d)
    finger angles            20           finger velocities        20
    root lin / ang velocity  3 + 3        (root frame)
    future finger targets - current               20 N
    future root position deltas                     3 N   (root frame)
    future root rotations relative to the current   6 N
    20 hand points (15 phalanx origins + 5 tips) relative to the palm   60
    their future deltas (reference - current)                          60 N
    object position / rotation relative to the hand                    3 + 6
    object linear / angular velocity (root frame)                      3 + 3
    future object position deltas / relative rotations                 3 N + 6 N

Action (``action_to_control``), clipped to [-1, 1]: residual PD targets around the reference of
the frame being reached (root position +-0.1 m and root rotation +-0.3 rad, both about the
current root frame's axes; fingers +-1.2 x half the joint range), then, if compensation is on,
the compensation force (x 2.5 N) and torque (x 0.125 N m), also along the root axes, applied in
world frame at the object's centre of mass.
"""

from __future__ import annotations

import numba
import numpy as np

from hoic import geometry

NUM_FINGER = 20
NUM_POINTS = 20  # 15 phalanx origins + 5 fingertips
GRAVITY_DIR = np.array([0.0, 0.0, -1.0])


quat_to_mat = geometry.quat_to_mat  # (..., 4) wxyz -> (..., 3, 3), for the env's batched state


def observation_size(future_frames: int, root_rotation: str = "gravity") -> int:
    n = future_frames
    root = {"gravity": 3, "world_6d": 6}[root_rotation]
    return root + 20 + 20 + 6 + 20 * n + 3 * n + 6 * n + 60 + 60 * n + 9 + 6 + 9 * n


def observation(
    root_pos: np.ndarray,
    root_rot: np.ndarray,
    finger_q: np.ndarray,
    finger_qd: np.ndarray,
    root_linvel: np.ndarray,
    root_angvel: np.ndarray,
    points: np.ndarray,
    object_pos: np.ndarray,
    object_rot: np.ndarray,
    object_linvel: np.ndarray,
    object_angvel: np.ndarray,
    ref_finger_q: np.ndarray,
    ref_root_pos: np.ndarray,
    ref_root_rot: np.ndarray,
    ref_points: np.ndarray,
    ref_object_pos: np.ndarray,
    ref_object_rot: np.ndarray,
    root_rotation: str = "gravity",
    frames: np.ndarray | None = None,
) -> np.ndarray:
    """State s_t of Eq. 2 for E envs with N future reference frames, float32 (E, D).

    Current state (world frame): root_pos (E, 3), root_rot (E, 3, 3), finger_q / finger_qd
    (E, 20) rad and rad/s, root_linvel / root_angvel (E, 3) m/s and rad/s, points (E, 20, 3),
    object_pos (E, 3), object_rot (E, 3, 3), object_linvel / object_angvel (E, 3).
    Reference at t+1..t+N: ref_finger_q (E, N, 20), ref_root_pos (E, N, 3), ref_root_rot
    (E, N, 3, 3), ref_points (E, N, 20, 3), ref_object_pos (E, N, 3), ref_object_rot (E, N, 3, 3);
    or, with ``frames`` (E, N) ints, the reference's per-frame tables (F, 20), (F, 3), ..., read
    at those frames (the env's way: no gathered copies).
    """
    if root_rotation not in ("gravity", "world_6d"):
        raise ValueError(f"root_rotation must be 'gravity' or 'world_6d', got {root_rotation!r}")
    if frames is None:  # per-env reference arrays: tables of E N rows, read in order
        E, N = np.shape(ref_finger_q)[:2]
        frames = np.arange(E * N).reshape(E, N)
        ref_finger_q, ref_root_pos, ref_root_rot, ref_points, ref_object_pos, ref_object_rot = (
            np.reshape(a, (E * N,) + np.shape(a)[2:])
            for a in (ref_finger_q, ref_root_pos, ref_root_rot, ref_points, ref_object_pos, ref_object_rot)
        )
    frames = np.asarray(frames, np.int64)
    E, N = frames.shape
    out = np.empty((E, observation_size(N, root_rotation)), np.float32)
    arrays = (root_pos, root_rot, finger_q, finger_qd, root_linvel, root_angvel, points, object_pos,
              object_rot, object_linvel, object_angvel, ref_finger_q, ref_root_pos, ref_root_rot,
              ref_points, ref_object_pos, ref_object_rot)  # fmt: skip
    # any strides: the compiled loop reads views of the sim's and the reference's arrays as they are
    _observation(*(np.asarray(a, float) for a in arrays), frames, root_rotation == "gravity", out)
    return out


# Why compiled: the state is ~16 small products and gathers per env; as numpy array operations
# their fixed cost per call made the state a tenth of the env's Python time at tens of envs.
@numba.njit(cache=True)
def _vec(out, e, o, v, R) -> int:
    """out[e, o:o+3] = v R (the world vector v in the frame R's columns span); returns o + 3."""
    for j in range(3):
        out[e, o + j] = v[0] * R[0, j] + v[1] * R[1, j] + v[2] * R[2, j]
    return o + 3


@numba.njit(cache=True)
def _rel6d(out, e, o, R, A, B) -> int:
    """out[e, o:o+6] = the first two columns of R^T A B (the continuous 6-D rotation
    representation); returns o + 6."""
    for c in range(2):
        for i in range(3):
            acc = 0.0
            for k in range(3):
                # (R^T A B)[i, c] = sum_k (R^T A)[i, k] B[k, c]
                rta = R[0, i] * A[0, k] + R[1, i] * A[1, k] + R[2, i] * A[2, k]
                acc += rta * B[k, c]
            out[e, o + 3 * c + i] = acc
    return o + 6


@numba.njit(cache=True)
def _observation(root_pos, root_rot, finger_q, finger_qd, root_linvel, root_angvel, points, object_pos,
                 object_rot, object_linvel, object_angvel, ref_finger_q, ref_root_pos, ref_root_rot,
                 ref_points, ref_object_pos, ref_object_rot, frames, gravity, out):  # fmt: skip
    """The state's layout (module docstring), env by env, written into out (E, D) float32; the
    reference tables are read at rows ``frames`` (E, N)."""
    E, N = frames.shape[0], frames.shape[1]
    eye = np.eye(3)
    d = np.empty(3)
    Rc = np.empty((3, 3))
    for e in range(E):
        R = root_rot[e]
        o = 0
        if gravity:
            for j in range(3):
                out[e, j] = -R[2, j]  # GRAVITY_DIR (0, 0, -1) in the root frame
            o = 3
        else:
            o = _rel6d(out, e, o, eye, R, eye)
        for j in range(NUM_FINGER):
            out[e, o + j] = finger_q[e, j]
            out[e, o + NUM_FINGER + j] = finger_qd[e, j]
        o += 2 * NUM_FINGER
        o = _vec(out, e, o, root_linvel[e], R)
        o = _vec(out, e, o, root_angvel[e], R)
        for i in range(N):
            for j in range(NUM_FINGER):
                out[e, o + j] = ref_finger_q[frames[e, i], j] - finger_q[e, j]
            o += NUM_FINGER
        for i in range(N):
            for m in range(3):
                d[m] = ref_root_pos[frames[e, i], m] - root_pos[e, m]
            o = _vec(out, e, o, d, R)
        for i in range(N):
            o = _rel6d(out, e, o, R, ref_root_rot[frames[e, i]], eye)
        for p in range(NUM_POINTS):
            for m in range(3):
                d[m] = points[e, p, m] - root_pos[e, m]
            o = _vec(out, e, o, d, R)
        for i in range(N):
            for p in range(NUM_POINTS):
                for m in range(3):
                    d[m] = ref_points[frames[e, i], p, m] - points[e, p, m]
                o = _vec(out, e, o, d, R)
        for m in range(3):
            d[m] = object_pos[e, m] - root_pos[e, m]
        o = _vec(out, e, o, d, R)
        o = _rel6d(out, e, o, R, object_rot[e], eye)
        o = _vec(out, e, o, object_linvel[e], R)
        o = _vec(out, e, o, object_angvel[e], R)
        for i in range(N):
            for m in range(3):
                d[m] = ref_object_pos[frames[e, i], m] - object_pos[e, m]
            o = _vec(out, e, o, d, R)
        # rotation taking the current object orientation to the future one, in the root frame:
        # R_t^T (R_ref R_cur^T) R_t
        for i in range(N):
            A = ref_object_rot[frames[e, i]]
            C = object_rot[e]
            for r in range(3):
                for c in range(3):
                    Rc[r, c] = A[r, 0] * C[c, 0] + A[r, 1] * C[c, 1] + A[r, 2] * C[c, 2]
            o = _rel6d(out, e, o, R, Rc, R)


def action_size(compensation: bool) -> int:
    return 26 + (6 if compensation else 0)


def action_to_control(
    action: np.ndarray,
    ref_pose: np.ndarray,
    root_rot: np.ndarray,
    finger_half_range: np.ndarray,
    root_pos_scale: float,
    root_rot_scale: float,
    finger_scale: float,
    force_scale: float,
    torque_scale: float,
    compensation: bool,
    ref_vel: np.ndarray | None = None,
    lead: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Map policy actions to PD targets and the compensation wrench (Eq. 3 and Sec. 3.1).

    Args:
        action: (E, 32) or (E, 26) without compensation; clipped to [-1, 1] here.
        ref_pose: (E, 26) reference hand pose of the frame the step reaches (t+1), the same frame
            the reward compares with (the public code's PD target lagged one frame).
        root_rot: (E, 3, 3) current root rotation (residual axes).
        finger_half_range: (20,) half of each finger joint's range (rad).
        ref_vel, lead: the reference's velocity (E, 26: root linear, world angular, finger rates)
            and per-DoF lead times (26,) s: the PD target is moved ``lead`` ahead along the
            reference (kv / kp of each actuator: a position servo tracking a moving target lags
            by kv / kp times its speed, 0.1 s for this hand, which the lead cancels). None: no lead.

    Returns:
        ctrl (E, 26) PD targets (root position, root rotation vector, finger angles),
        wrench (E, 6) compensation force (N) and torque (N m) in world frame,
        clipped action (E, A).
    """
    a = np.asarray(action, float)
    a = np.clip(np.where(np.isnan(a), 0.0, a), -1.0, 1.0)
    ctrl = np.empty_like(ref_pose)

    def world(v):  # (E, 3) along the root axes -> world
        return (root_rot @ v[..., None])[..., 0]

    base = ref_pose
    rot_lead = 0.0
    if lead is not None and ref_vel is not None:
        base = ref_pose.copy()
        base[:, :3] += lead[:3] * ref_vel[:, :3]
        base[:, 6:] += lead[6:] * ref_vel[:, 6:]
        # the ball joint's servo compares rotation vectors and damps the body-frame angular
        # velocity: it lags by kv / kp x that velocity, added in rotation-vector space
        rot_lead = lead[3:6] * geometry.rotvec_apply(-ref_pose[:, 3:6], ref_vel[:, 3:6])  # R_ref^T w
    ctrl[:, :3] = base[:, :3] + root_pos_scale * world(a[:, :3])
    # target rotation = exp(delta_world) * R_ref, delta given about the current root axes
    # (composed as quaternions: the same rotation, without a matrix -> rotation vector solve)
    delta = root_rot_scale * world(a[:, 3:6])
    target = geometry.quat_mul(geometry.rotvec_to_quat(delta), geometry.rotvec_to_quat(ref_pose[:, 3:6]))
    ctrl[:, 3:6] = geometry.quat_to_rotvec(target) + rot_lead
    ctrl[:, 6:] = base[:, 6:] + finger_scale * finger_half_range * a[:, 6:26]
    wrench = np.zeros((a.shape[0], 6))
    if compensation:
        wrench[:, :3] = force_scale * world(a[:, 26:29])
        wrench[:, 3:] = torque_scale * world(a[:, 29:32])
    return ctrl, wrench, a
