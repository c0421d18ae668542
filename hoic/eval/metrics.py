"""The paper's evaluation metrics (Sec. 4.2) as pure array functions, plus 3-D errors.

Every function maps arrays to arrays or floats: no MuJoCo data, no files. The stateful parts
(contacts from the collision models, object masks rendered with hand occlusion, the surface
contact QP per frame) live in ``hoic.eval.evaluate``, which hands their plain arrays to these functions.

Units: metres, seconds, radians in; the reported numbers use the paper's units
(pixels, percent, millimetres, cm/s^2, degrees). Frames follow CONTRIBUTING.md (world z up,
OpenCV camera, quaternions wxyz).

Conventions chosen here (the paper leaves them open; docs/metrics.md):

* Finite differences at the frame rate ``fps``: velocities at half steps
  v_{t+1/2} = (x_{t+1} - x_t) fps, accelerations a_t = (v_{t+1/2} - v_{t-1/2}) fps, velocities
  at frames v_t = (v_{t-1/2} + v_{t+1/2}) / 2. Exact for constant acceleration (and for constant
  angular acceleration about a fixed axis); the first and last frame have no acceleration (NaN).
* Phys. is the percentage of interior frames (those with an acceleration) that are plausible;
  the per-frame test is ``hoic.sim.contact_model.phys_plausible`` on the residual of the surface
  contact QP (``hoic.eval.evaluate`` runs it), not re-implemented here.
* Penetration: per frame with hand-object contact, the deepest contact point's depth inside the
  reconstructed mesh (max(0, signed distance), positive inside); averaged over those frames.
* Smoothness: mean over interior frames and points of the acceleration magnitude.
"""

from __future__ import annotations

import numpy as np

from hoic import geometry
from hoic.camera import to_pixels

# ----------------------------------------------------------------------------- finite differences


def half_step_velocity(x: np.ndarray, fps: float) -> np.ndarray:
    """(T, ...) positions -> (T-1, ...) velocities at half steps t + 1/2 (units per second)."""
    x = np.asarray(x, float)
    return np.diff(x, axis=0) * fps


def acceleration(x: np.ndarray, fps: float) -> np.ndarray:
    """Second finite difference at the frame rate: (T, ...) -> (T, ...), NaN at the first and
    last frame (and everywhere when T < 3). Units per second squared."""
    x = np.asarray(x, float)
    out = np.full(x.shape, np.nan)
    if len(x) >= 3:
        out[1:-1] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) * fps * fps
    return out


def frame_velocity(x: np.ndarray, fps: float) -> np.ndarray:
    """Central-difference velocity at frames (T, ...), one-sided at the ends, zero when T < 2."""
    x = np.asarray(x, float)
    if len(x) < 2:
        return np.zeros_like(x)
    return frame_velocity_from_half(half_step_velocity(x, fps))


def angular_motion(quats: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """World-frame angular velocity and acceleration (T, 3) each from a quaternion sequence (T, 4).

    Half-step angular velocities come from the relative rotation q_{t+1} q_t^-1 (world frame,
    never Euler-angle rates); w_t is their mean, wdot_t their difference times fps (NaN at ends).
    """
    q = np.asarray(quats, float)
    T = len(q)
    w = np.zeros((T, 3))
    wdot = np.full((T, 3), np.nan)
    if T < 2:
        return w, wdot
    rel = geometry.quat_mul(q[1:], geometry.quat_conj(q[:-1]))
    wh = geometry.quat_to_rotvec(rel) * fps  # (T-1, 3) at t + 1/2
    w = frame_velocity_from_half(wh)
    if T >= 3:
        wdot[1:-1] = (wh[1:] - wh[:-1]) * fps
    return w, wdot


def frame_velocity_from_half(vh: np.ndarray) -> np.ndarray:
    """(T-1, ...) half-step velocities -> (T, ...) velocities at frames (ends one-sided)."""
    if len(vh) == 1:
        return np.concatenate([vh, vh])
    return np.concatenate([vh[:1], 0.5 * (vh[1:] + vh[:-1]), vh[-1:]])


# ------------------------------------------------------------------------------------------ APE


def project_points(points: np.ndarray, K: np.ndarray, world_from_camera: np.ndarray) -> np.ndarray:
    """World points (..., 3) -> pixels (u, v) (..., 2) with the capture's own camera.

    K (3, 3) intrinsics, world_from_camera (4, 4), OpenCV camera frame (pixel centres at
    integer coordinates). Points at or behind the camera give NaN.
    """
    cam_from_world = np.linalg.inv(np.asarray(world_from_camera, float))
    return to_pixels(np.asarray(points, float) @ cam_from_world[:3, :3].T + cam_from_world[:3, 3], K)


def pixel_errors(est_px: np.ndarray, label_px: np.ndarray) -> np.ndarray:
    """Per-point pixel distance (...,) ; NaN where the label (or the estimate) is NaN."""
    return np.linalg.norm(np.asarray(est_px, float) - np.asarray(label_px, float), axis=-1)


def average_pixel_error(est_px: np.ndarray, label_px: np.ndarray) -> float:
    """APE (Sec. 4.2): mean pixel distance of the projected fingertips (T, 5, 2) to the labelled
    ones (T, 5, 2) over every labelled (frame, fingertip); NaN labels are skipped. NaN if none."""
    e = pixel_errors(est_px, label_px)
    return float(np.nanmean(e)) if np.isfinite(e).any() else float("nan")


# ------------------------------------------------------------------------------------------ IoU


def mask_iou(pred: np.ndarray, label: np.ndarray) -> float:
    """Intersection over union of two boolean masks (H, W); NaN when both are empty."""
    pred = np.asarray(pred, bool)
    label = np.asarray(label, bool)
    union = np.count_nonzero(pred | label)
    if union == 0:
        return float("nan")
    return np.count_nonzero(pred & label) / union


# ---------------------------------------------------------------------------- object dynamics


def object_com_trajectory(object_pose: np.ndarray, com_local: np.ndarray) -> np.ndarray:
    """Centre of mass in world (T, 3) from object poses (T, 7) and the com in the object frame."""
    R = geometry.quat_to_mat(np.asarray(object_pose, float)[:, 3:7])
    return np.asarray(object_pose, float)[:, :3] + R @ np.asarray(com_local, float)


# ----------------------------------------------------------------------------------- Phys.


def phys_percentage(plausible: np.ndarray, valid: np.ndarray) -> float:
    """Percentage of ``valid`` frames (T,) bool that are ``plausible`` (T,) bool; NaN if none."""
    valid = np.asarray(valid, bool)
    if not valid.any():
        return float("nan")
    return 100.0 * float(np.mean(np.asarray(plausible, bool)[valid]))


def moving_frames(
    com_velocity: np.ndarray, omega: np.ndarray, rest_speed: float, rest_angular_speed: float
) -> np.ndarray:
    """(T,) bool: the object moves, ||v_com|| > rest_speed (m/s) or ||w|| > rest_angular_speed
    (rad/s). A moving frame without any contact is implausible whatever its residual (a free
    fall has none; ``hoic.sim.contact_model.phys_plausible``)."""
    v = np.linalg.norm(np.asarray(com_velocity, float), axis=-1)
    w = np.linalg.norm(np.asarray(omega, float), axis=-1)
    return (v > rest_speed) | (w > rest_angular_speed)


def weight_ratio(force: np.ndarray, mass: float, gravity: np.ndarray) -> np.ndarray:
    """Per-frame ||f|| / (m ||g||) (T,) of a force (T, 3) in N on an object of ``mass`` kg: the
    share of the object's weight it could carry (1 = all of it). The virtual-force column uses it
    on the non-contact force that held the object. NaN where f is, and everywhere without gravity."""
    weight = float(mass) * float(np.linalg.norm(np.asarray(gravity, float)))
    f = np.linalg.norm(np.asarray(force, float), axis=-1)
    return f / weight if weight > 0 else np.full(f.shape, np.nan)


# ------------------------------------------------------------------------------- penetration


def penetration_per_frame(depth: np.ndarray, contact_frame: np.ndarray, n_frames: int) -> np.ndarray:
    """Deepest penetration per frame (T,) in the units of ``depth``; NaN for frames without contact.

    depth (K,): signed distance of each contact point inside the reconstructed mesh (positive
    inside); contact_frame (K,) its frame index. Points outside count as 0 depth.
    """
    out = np.full(n_frames, np.nan)
    d = np.maximum(np.asarray(depth, float), 0.0)
    f = np.asarray(contact_frame, np.int64)
    if len(f):
        out[np.unique(f)] = 0.0
        np.maximum.at(out, f, d)
    return out


def mean_penetration(per_frame: np.ndarray) -> float:
    """Mean over frames with contact (non-NaN) of ``penetration_per_frame``; 0 when the motion has
    no contact at all (nothing penetrates)."""
    per_frame = np.asarray(per_frame, float)
    return float(np.nanmean(per_frame)) if np.isfinite(per_frame).any() else 0.0


# -------------------------------------------------------------------------------- smoothness


def acceleration_magnitude(points: np.ndarray, fps: float) -> np.ndarray:
    """Per-frame mean acceleration magnitude (T,) of points (T, P, 3) or (T, 3), in units/s^2;
    NaN at the first and last frame."""
    p = np.asarray(points, float)
    if p.ndim == 2:
        p = p[:, None, :]
    a = np.linalg.norm(acceleration(p, fps), axis=-1)
    return a.mean(axis=1)


def smoothness(points: np.ndarray, fps: float) -> float:
    """Smoothness (Sec. 4.2, after ManipNet): mean acceleration magnitude of points (T, P, 3)
    (metres) over interior frames and points, in cm/s^2 (lower is smoother). NaN if T < 3."""
    a = acceleration_magnitude(points, fps)
    return 100.0 * float(np.nanmean(a)) if np.isfinite(a).any() else float("nan")


# -------------------------------------------------------------------------------- 3-D errors


def point_errors_mm(est: np.ndarray, gt: np.ndarray) -> float:
    """Mean Euclidean distance (mm) of matching points (..., 3), NaN ground truth skipped."""
    e = np.linalg.norm(np.asarray(est, float) - np.asarray(gt, float), axis=-1)
    return 1e3 * float(np.nanmean(e)) if np.isfinite(e).any() else float("nan")


def object_pose_errors(
    est_pose: np.ndarray,
    gt_true_pose: np.ndarray,
    object_from_true: np.ndarray,
    com_local: np.ndarray,
    any_rotation: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame object position (mm, at the centre of mass) and rotation (deg) errors, (T,) each.

    The estimate is a pose of the reconstructed (canonical) object frame; the ground truth a pose
    of the true mesh's frame. ``object_from_true`` (4, 4) maps true-mesh coordinates into the
    reconstructed frame (x_obj = object_from_true x_true), so the true pose of the reconstructed
    frame is world_from_true @ inv(object_from_true). NaN where the ground truth is NaN.

    ``object_from_true`` may also be (K, 4, 4): the alignment composed with each of the true shape's
    symmetries (``hoic.object.symmetry.shape_symmetries``). A symmetric object's pose is only
    defined up to its symmetries (a plain box looks the same turned 180 degrees about any axis), so
    each frame takes the candidate with the smallest rotation error, as the symmetry-aware pose
    errors of the BOP benchmark do; the position error is measured with that same candidate.
    ``any_rotation``: every rotation about the centre of mass is a symmetry of the true shape (a
    sphere, ``hoic.object.symmetry.symmetry_group``): the closest symmetric pose has the estimate's
    own rotation, so the rotation error is 0 and the position error is that of the centre of mass.
    """
    est = geometry.pose_to_mat(np.asarray(est_pose, float))
    gt = np.asarray(gt_true_pose, float)
    cands = np.asarray(object_from_true, float).reshape(-1, 4, 4)
    T = len(gt)
    pos, rot = np.full(T, np.nan), np.full(T, np.nan)
    ok = np.isfinite(gt).all(axis=-1) & np.isfinite(est).all(axis=(-1, -2))
    if not ok.any():
        return pos, rot
    # (n, K, 4, 4): true pose of the reconstructed frame under each candidate alignment
    gt_obj = geometry.pose_to_mat(gt[ok])[:, None] @ np.linalg.inv(cands)[None]
    ang = geometry.rot_angle_between(est[ok, None, :3, :3], gt_obj[..., :3, :3])
    best = np.argmin(ang, axis=1)
    if any_rotation:
        ang = np.zeros_like(ang)
    n = np.arange(len(best))
    c = np.append(np.asarray(com_local, float), 1.0)
    pos[ok] = 1e3 * np.linalg.norm((est[ok] @ c)[:, :3] - (gt_obj[n, best] @ c)[:, :3], axis=-1)
    rot[ok] = np.degrees(ang[n, best])
    return pos, rot


def nanmean_rows(x: np.ndarray) -> np.ndarray:
    """Mean over the last axis ignoring NaN; NaN for rows with no finite value (no warning)."""
    x = np.asarray(x, float)
    ok = np.isfinite(x)
    n = ok.sum(axis=-1)
    s = np.where(ok, x, 0.0).sum(axis=-1)
    return np.where(n > 0, s / np.maximum(n, 1), np.nan)


def nanmean(x: np.ndarray) -> float:
    """Mean of the finite entries, NaN when there is none (no warning)."""
    x = np.asarray(x, float)
    return float(x[np.isfinite(x)].mean()) if np.isfinite(x).any() else float("nan")
