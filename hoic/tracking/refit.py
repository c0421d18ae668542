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
   ICP with its Tukey kernel) from each. A fit is judged by its *score* (``_score``): the share of
   the model the camera sees through (``ObjectTracker.free_space``) plus the share of observed
   points farther than ``explain_m`` from the model. A wrong spin either puts the handle where
   the camera sees the table behind (the first) or leaves the observed handle unexplained (the
   second: fitness alone does not see it, the handle lies within ICP's reach of the body). The
   tracker's pose wins only with a score below ``score_ratio`` times the other's.
2. A fit scoring above ``spin_score`` is searched again from ``spin_hypotheses`` turns about the
   vertical through the model's centre (an object resting on the table turns about the vertical
   only); a turn wins the same way.
   Where the model maps onto itself under a turn (a box's half turns; ``symmetries``), every fit
   is taken in its equivalent closest to the pose it started from (``_nearest_equivalent``): the
   data cannot tell the turned fit from the unturned one, and a reference whose box flips half a
   turn between two frames asks the policy (and the object controller) to spin a held box.
3. The refit's placement is offset from the tracker's by a constant wherever the two agree on the
   rotation: the tracker's frame alignment's error, or the model's surface bias (a model thicker
   than the object moves a fit of its visible side away from the camera). The captures cannot tell
   which, so with ``offset: tracker`` that constant (the median over the frames agreeing within
   ``agree_deg``, world frame) is removed and only what the refit changes about it is kept
   (``_keep_offset``); ``offset: model`` keeps the refit's own placement.
4. Per-frame ICP jitters; the tracker's motion does not, so what is smoothed is the *correction*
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
    explain_m: float = 0.004,
    score_ratio: float = 0.75,
    spin_hypotheses: int = 12,
    spin_score: float = 0.12,
    offset: str = "tracker",
    agree_deg: float = 3.0,
    window: int = 31,
    seed: int = 0,
    symmetries: np.ndarray | None = None,
) -> tuple[np.ndarray, dict]:
    """(world_from_object (T, 4, 4) refit, summary). ``world_from_object``: the tracker's poses in
    the model's frame (T, 4, 4); ``lost`` (T,) frames without a fit of their own; ``frames``: per
    frame (depth m, object mask) at processing resolution, intrinsics ``K`` and image ``shape``
    (h, w); ``model``: the object model's surface points with normals, object frame;
    ``symmetries`` (K, 4, 4): the turns about its centre of mass that map it onto itself, object
    frame (``hoic.object.symmetry.symmetry_group``; None: the identity alone)."""
    if offset not in ("tracker", "model"):
        raise ValueError(f"kinematic.offset: {offset!r} is not one of tracker, model")
    T1 = np.asarray(world_from_object, float)
    tracker = ObjectTracker(
        K, shape[1], shape[0], world_from_camera, num_points=num_points, icp_max_dist_m=icp_max_dist_m,
        icp_iterations=icp_iterations, tukey_m=tukey_m, free_space_margin_m=free_space_margin_m, seed=seed,
    )  # fmt: skip
    tracker.use_model(model)
    centre = np.asarray(model.points).mean(axis=0)
    T2 = T1.copy()
    fitted = np.zeros(len(T1), bool)
    spins = searched = flips = 0
    scores = []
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
        best = None  # (score, pose)
        for s in (start, T1[t]):
            W, res = tracker.fit(src, s)
            if res.fitness < min_fitness:
                continue
            c = (_score(tracker, src, W, explain_m), W)
            if best is None or c[0] < score_ratio * best[0]:
                best = c
        if best is None:
            continue
        scores.append(best[0])
        if spin_hypotheses > 1 and best[0] > spin_score:
            searched += 1
            turned = _spin_search(tracker, src, best[1], centre, spin_hypotheses, min_fitness, explain_m)
            if turned is not None and turned[0] < score_ratio * best[0]:
                best = turned
                spins += 1
        T2[t], k = _nearest_equivalent(best[1], start, symmetries)
        flips += k > 0
        fitted[t] = True
    D = np.linalg.inv(T1) @ T2
    off = np.zeros(3)
    if offset == "tracker":
        D, off = _keep_offset(D, T1, centre, fitted, agree_deg)
    if window > 1:
        D = _smooth(D, window)
    summary = {
        "frames": len(T1), "refit_frames": int(fitted.sum()), "spin_searches": searched, "spin_corrections": spins,
        "symmetric_turns": flips,
        "score_median": float(np.median(scores)) if scores else None, "offset_removed_mm": (off * 1e3).round(2).tolist(),
    }  # fmt: skip
    return T1 @ D, summary


def _nearest_equivalent(W: np.ndarray, anchor: np.ndarray, symmetries: np.ndarray | None) -> tuple[np.ndarray, int]:
    """(W @ S, k): of the poses equivalent to ``W`` under the model's symmetries S_k (object
    frame, identity first), the one whose rotation is closest to ``anchor``'s, and its index."""
    if symmetries is None or len(symmetries) < 2:
        return W, 0
    M = anchor[:3, :3].T @ W[:3, :3]
    k = int(np.argmax(np.einsum("ij,kji->k", M, symmetries[:, :3, :3])))  # the largest trace(M S_k)
    return W @ symmetries[k], k


def _score(tracker: ObjectTracker, src, W: np.ndarray, explain_m: float) -> float:
    """Lower is better: the share of the model the camera sees through at pose ``W`` plus the
    share of the observed points ``src`` farther than ``explain_m`` from it."""
    return tracker.free_space(W) + float(np.mean(tracker.residuals(src, W) > explain_m))


def _spin_search(tracker: ObjectTracker, src, W0: np.ndarray, centre: np.ndarray, n: int, min_fitness: float,
                 explain_m: float) -> tuple | None:  # fmt: skip
    """(score, pose) of the best-scoring ICP fit from the ``n - 1`` turns of ``W0`` about the
    vertical through the model's centre (None if none fits)."""
    c = geometry.transform_points(W0, centre[None])[0]
    found = None
    for k in range(1, n):
        Rz = np.eye(4)
        Rz[:3, :3] = geometry.rotvec_to_mat(np.array([0.0, 0.0, 2.0 * np.pi * k / n]))
        Rz[:3, 3] = c - Rz[:3, :3] @ c
        W, res = tracker.fit(src, Rz @ W0)
        if res.fitness < min_fitness:
            continue
        sc = _score(tracker, src, W, explain_m)
        if found is None or sc < found[0]:
            found = (sc, W)
    return found


def _keep_offset(D: np.ndarray, T1: np.ndarray, centre: np.ndarray, fitted: np.ndarray, agree_deg: float):
    """(corrections D with the tracker's placement kept, the offset removed (3,) m, world frame).
    ``D`` (T, 4, 4): the refit poses relative to the tracker's ``T1``, object frame. Each one's
    translation is split into the turn about the model's centre and a residual shift; the median
    shift (world frame) over the refit frames whose rotation agrees within ``agree_deg`` is the
    constant offset between the two placements, and is removed from every frame. With no such frame
    (the tracker's rotation wrong throughout) nothing is removed: the refit's own placement, as
    ``offset: model``; the summary's ``offset_removed_mm`` is then zero."""
    R = D[:, :3, :3]
    turn = centre - R @ centre
    shift_w = np.einsum("tij,tj->ti", T1[:, :3, :3], D[:, :3, 3] - turn)
    agree = fitted & (geometry.rot_angle_between(np.eye(3), R) < np.radians(agree_deg))
    off = np.median(shift_w[agree], axis=0) if agree.any() else np.zeros(3)
    out = D.copy()
    out[:, :3, 3] = turn + np.einsum("tji,tj->ti", T1[:, :3, :3], shift_w - off)
    return out, off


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
    track: dict,
    object_pose: np.ndarray,
    mesh,
    capture_dir,
    *,
    model_points: int = 4000,
    symmetry_tol_mm: float = 1.5,
    seed: int = 0,
    **kw,
) -> tuple[np.ndarray, dict]:
    """(object_pose (T, 7) refit, summary) of one capture: ``track`` is its ``track.npz`` (with the
    fit masks), ``object_pose`` its poses in the frame of ``mesh`` (trimesh, the object model),
    ``capture_dir`` the raw capture (its depth); the model's symmetries are decided to
    ``symmetry_tol_mm``; ``kw``: ``refit_poses``'s options."""
    import trimesh

    from hoic.capture import Capture
    from hoic.object.symmetry import symmetry_group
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
    # any_rotation=False: the grid turns found, never "every turn" (the identity alone) for a round shape
    syms, _ = symmetry_group(mesh, tol_mm=symmetry_tol_mm, seed=seed, any_rotation=False)
    W2, summary = refit_poses(
        W, lost, frames(), K, (h, w), track["world_from_camera"], model, seed=seed, symmetries=syms, **kw
    )
    summary["symmetries"] = len(syms)
    return np.array([geometry.mat_to_pose(x) for x in W2]), summary
