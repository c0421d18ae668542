"""Object poses refit to the finished object model: the ``kinematic`` rule's second pass.

The tracker's own model (``ObjectTracker``) holds only the side seen so far, and while a hand hides
what fixes the pose (a mug's handle) it fuses fits that matched the new side onto the known one at
a wrong spin. Nothing later undoes that: the synthetic mug set down after its second grasp stayed
40-60 degrees off about its axis, fitness 1, with its handle in plain view. The object stage's
model is built from every capture and closed by free-space carving, so it holds the whole object,
handle included. This pass fits each frame's object points (the tracker's segmentation, stored in
``track.npz``) to that model:

1. Start from the last refit pose moved by the tracker's motion since (so a correction persists)
   and from the tracker's own pose; ICP (``ObjectTracker.fit``: the tracker's own point-to-plane
   ICP with its Tukey kernel) from each. The tracker's pose wins only if it fits about as well
   (fitness within ``spin_fitness_tol``) and sees through less than half as much of the model
   (``ObjectTracker.free_space``).
2. A fit that still sees through more than ``spin_free_space`` of the model is searched again
   from ``spin_hypotheses`` turns about the vertical through the model's centre (an object resting
   on the table turns about the vertical only), the same way: a wrong spin puts the handle where
   the camera sees the table behind it.
3. Per-frame ICP jitters; the tracker's motion does not, so what is smoothed is the *correction*
   (the refit pose relative to the tracker's, in the object frame) over ``window`` frames (a
   rotation mean and a translation median), and the pose is the tracker's with it applied.

Frames the tracker lost or hid (``lost``) or with fewer than ``min_points`` object pixels keep
the tracker's motion with the last correction. Off-line only: the window is centred, so
``hoic live`` keeps the tracker's poses.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable

import numpy as np
import open3d as o3d

from hoic import geometry
from hoic.tracking.object_tracker import ObjectTracker

log = logging.getLogger(__name__)


def refit_poses(
    world_from_object: np.ndarray,
    lost: np.ndarray,
    frames: Iterable[tuple[np.ndarray, np.ndarray]],
    K: np.ndarray,
    shape: tuple[int, int],
    world_from_camera: np.ndarray,
    model: o3d.geometry.PointCloud,
    *,
    num_points: int = 500,
    icp_max_dist_m: float = 0.01,
    icp_iterations: int = 10,
    tukey_m: float = 0.005,
    free_space_margin_m: float = 0.01,
    min_points: int = 40,
    min_fitness: float = 0.3,
    spin_hypotheses: int = 12,
    spin_free_space: float = 0.05,
    spin_fitness_tol: float = 0.02,
    window: int = 31,
    seed: int = 0,
) -> tuple[np.ndarray, dict]:
    """(world_from_object (T, 4, 4) refit, summary). ``world_from_object``: the tracker's poses in
    the model's frame (T, 4, 4); ``lost`` (T,) frames without a fit of their own; ``frames``: per
    frame (depth m, object mask) at processing resolution, intrinsics ``K`` and image ``shape``
    (h, w); ``model``: the object model's surface points with normals, object frame."""
    T1 = np.asarray(world_from_object, float)
    tracker = ObjectTracker(
        K, shape[1], shape[0], world_from_camera, num_points=num_points, icp_max_dist_m=icp_max_dist_m,
        icp_iterations=icp_iterations, tukey_m=tukey_m, free_space_margin_m=free_space_margin_m, seed=seed,
    )  # fmt: skip
    tracker.use_model(model)
    centre = np.asarray(model.points).mean(axis=0)
    T2 = T1.copy()
    fitted = spins = 0
    t0 = time.perf_counter()
    for t, (depth, mask) in enumerate(frames):
        if t >= len(T1):
            break
        if t and t % 300 == 0:
            el = time.perf_counter() - t0
            log.info("refit: frame %d/%d, %.1f frames/s, ETA %.0f s", t, len(T1), t / el, el / t * (len(T1) - t))
        start = T1[t] if t == 0 else T2[t - 1] @ np.linalg.inv(T1[t - 1]) @ T1[t]
        T2[t] = start
        if lost[t] or np.count_nonzero(mask & (depth > 0)) < min_points:
            continue
        src = tracker.observe(depth, mask)
        best = None  # (fitness, free space, pose)
        for s in (start, T1[t]):
            W, res = tracker.fit(src, s)
            if res.fitness < min_fitness:
                continue
            c = (res.fitness, tracker.free_space(W), W)
            if best is None or (c[0] >= best[0] - spin_fitness_tol and c[1] < 0.5 * best[1]):
                best = c
        if best is None:
            continue
        if spin_hypotheses > 1 and best[1] > spin_free_space:
            turned = _spin_search(tracker, src, best, centre, spin_hypotheses, spin_fitness_tol)
            spins += turned is not best
            best = turned
        T2[t] = best[2]
        fitted += 1
    if window > 1:
        T2 = T1 @ _smooth(np.linalg.inv(T1) @ T2, window)
    return T2, {"frames": len(T1), "refit_frames": fitted, "spin_corrections": spins}


def _spin_search(tracker: ObjectTracker, src, best: tuple, centre: np.ndarray, n: int, tol: float) -> tuple:
    """The best of ICP from ``n`` turns of ``best``'s pose about the vertical through the model's
    centre: the one seeing through the least of the model among those fitting about as well
    (fitness within ``tol``); ``best`` itself unless that sees through less than half as much."""
    fit0, fs0, W0 = best
    c = geometry.transform_points(W0, centre[None])[0]
    found = best
    for k in range(1, n):
        Rz = np.eye(4)
        Rz[:3, :3] = geometry.rotvec_to_mat(np.array([0.0, 0.0, 2.0 * np.pi * k / n]))
        Rz[:3, 3] = c - Rz[:3, :3] @ c
        W, res = tracker.fit(src, Rz @ W0)
        if res.fitness < fit0 - tol:
            continue
        fs = tracker.free_space(W)
        if fs < found[1]:
            found = (res.fitness, fs, W)
    return found if found[1] < 0.5 * fs0 else best


def _smooth(D: np.ndarray, window: int) -> np.ndarray:
    """Each of the poses D (T, 4, 4) replaced by the mean rotation (the principal eigenvector of
    the sign-aligned quaternions' scatter) and the median translation of the ``window`` frames
    centred on it."""
    q = geometry.mat_to_quat(D[:, :3, :3])
    out = D.copy()
    h = window // 2
    for t in range(len(D)):
        qs = q[max(0, t - h): t + h + 1].copy()
        qs[qs @ q[t] < 0] *= -1
        _, V = np.linalg.eigh(qs.T @ qs)
        out[t, :3, :3] = geometry.quat_to_mat(V[:, -1])
        out[t, :3, 3] = np.median(D[max(0, t - h): t + h + 1, :3, 3], axis=0)
    return out


def refit_capture(
    track: dict, object_pose: np.ndarray, mesh, capture_dir, *, model_points: int = 4000, seed: int = 0, **kw
) -> tuple[np.ndarray, dict]:
    """(object_pose (T, 7) refit, summary) of one capture: ``track`` is its ``track.npz`` (with the
    fit masks), ``object_pose`` its poses in the frame of ``mesh`` (trimesh, the object model),
    ``capture_dir`` the raw capture (its depth); ``kw``: ``refit_poses``'s options."""
    import trimesh

    from hoic.capture import Capture
    from hoic.tracking.track import _downsample, _proc_intrinsics

    h, w = (int(x) for x in track["process_shape"])
    stride = int(track["process_stride"])
    K = _proc_intrinsics(np.asarray(track["K"], float), stride)
    pts, face = trimesh.sample.sample_surface_even(mesh, model_points, seed=seed)
    model = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    model.normals = o3d.utility.Vector3dVector(mesh.face_normals[face])
    cap = Capture.open(capture_dir)
    bits = track["object_mask_bits"]

    def frames():
        for i in range(len(bits)):
            mask = np.unpackbits(bits[i], count=h * w).reshape(h, w).astype(bool)
            yield _downsample(cap.depth(i), stride), mask

    W = np.array([geometry.pose_to_mat(p) for p in object_pose])
    lost = np.asarray(track["object_lost"], bool) | np.asarray(track["object_hidden"], bool)
    W2, summary = refit_poses(W, lost, frames(), K, (h, w), track["world_from_camera"], model, seed=seed, **kw)
    return np.array([geometry.mat_to_pose(x) for x in W2]), summary
