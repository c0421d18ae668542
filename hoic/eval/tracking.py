"""Evaluation-only helpers of the tracking stage: alignment of the reconstructed object to the true
mesh, and mesh distances. Ground truth enters here and nowhere in the tracker.

``object_from_true`` (4, 4) maps true-mesh coordinates into the canonical (reconstructed) object
frame, x_obj = object_from_true @ x_true, as ``hoic.eval.metrics.object_pose_errors`` expects it; it is
found by registering the true mesh's surface to the reconstructed one (``align_to_true``).
A symmetric shape registers equally well in several ways, so the alignment is stored with the
true shape's symmetries (``hoic.object.symmetry``) and the pose errors take the closest of them.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from hoic.capture import write_json
from hoic.object.canonical import downsampled_cloud, principal_axis_frames
from hoic.object.symmetry import axis_rotations, symmetry_group


def surface_points(mesh: trimesh.Trimesh, n: int, seed: int = 0) -> np.ndarray:
    """n points sampled uniformly on the surface (reproducible)."""
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(pts)


def align_to_true(
    mesh: trimesh.Trimesh,
    true_mesh: trimesh.Trimesh,
    *,
    voxel_m: float = 0.003,
    seed: int = 0,
    turn_step_deg: float = 30.0,
    refine: int = 6,
) -> tuple[np.ndarray, float]:
    """object_from_true (4, 4) and the registration fitness (true points within 2 voxels): the
    alignment with the smallest Chamfer distance between the meshes, searched from a grid of starts.

    Each start pairs the principal axes of both surfaces (the 4 proper sign choices of the
    reconstruction's) turned about one of the reconstruction's axes in ``turn_step_deg`` steps, and
    is refined by point-to-plane ICP on 2-voxel clouds; the ``refine`` best by a sampled Chamfer
    distance are refined again on ``voxel_m`` clouds and the closest by the exact one wins. Why a
    grid and not feature matching (FPFH + RANSAC): a cup's near-degenerate axes leave several
    local optima, and RANSAC's pick among them changed with float noise in the mesh file, so the
    same reconstruction was reported at two Chamfer distances. Why not the highest fitness: a
    reconstructed mug with its cup's inside filled covered more true points with the handle on the
    wrong side of the cup (docs/benchmarks.md), and every pose error is measured through this."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    reg = o3d.pipelines.registration
    src = surface_points(true_mesh, 20000, seed)
    tgt = surface_points(mesh, 20000, seed + 1)

    def icp(s, t, T0, dist):
        est, stop = reg.TransformationEstimationPointToPlane(), reg.ICPConvergenceCriteria(max_iteration=30)
        return np.asarray(reg.registration_icp(s, t, dist, T0, est, stop).transformation)

    coarse_s, coarse_t = downsampled_cloud(src, None, 2 * voxel_m), downsampled_cloud(tgt, None, 2 * voxel_m)
    fine_s, fine_t = downsampled_cloud(src, None, voxel_m), downsampled_cloud(tgt, None, voxel_m)
    Fs = principal_axis_frames(np.asarray(coarse_s.points))[0]
    # the identity once, then each axis's other turns
    turns = np.concatenate([np.eye(3)[None]] + [axis_rotations(a, turn_step_deg)[1:] for a in range(3)])
    starts = []
    for Ft in principal_axis_frames(np.asarray(coarse_t.points)):
        for R in turns:
            T = np.eye(4)
            T[:3, :3] = R
            starts.append(Ft @ T @ np.linalg.inv(Fs))
    coarse = [icp(coarse_s, coarse_t, icp(coarse_s, coarse_t, T0, 8 * voxel_m), 4 * voxel_m) for T0 in starts]
    a_pts, b_pts = src[::4], tgt[::4]
    a_tree, b_tree = cKDTree(a_pts), cKDTree(b_pts)

    def sampled_chamfer(T):  # each direction in its own cloud's frame: two trees for every candidate
        R, t = T[:3, :3], T[:3, 3]
        return b_tree.query(a_pts @ R.T + t)[0].mean() + a_tree.query((b_pts - t) @ R)[0].mean()

    best = (np.eye(4), np.inf)
    for i in np.argsort([sampled_chamfer(T) for T in coarse])[:refine]:
        T = icp(fine_s, fine_t, coarse[i], 2 * voxel_m)
        aligned = true_mesh.copy()
        aligned.apply_transform(T)
        d = chamfer_mm(mesh, aligned, n=5000, seed=seed)
        if d < best[1]:
            best = (T, d)
    fit = reg.evaluate_registration(fine_s, fine_t, 2 * voxel_m, best[0]).fitness
    return best[0], float(fit)


def surface_distance(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Unsigned distance (m) of points (N, 3) to a triangle mesh's surface (open3d ray casting)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    tm = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(np.asarray(mesh.vertices, float)),
        o3d.utility.Vector3iVector(np.asarray(mesh.faces, np.int32)),
    )
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(tm))
    return scene.compute_distance(o3d.core.Tensor(np.asarray(points, np.float32))).numpy()


def chamfer_mm(a: trimesh.Trimesh, b: trimesh.Trimesh, n: int = 20000, seed: int = 0) -> float:
    """Symmetric Chamfer distance, mm: the mean of both directions' mean distance from points sampled
    on one surface to the other surface (exact point-to-triangle distances, no sampling floor)."""
    da = surface_distance(surface_points(a, n, seed), b)
    db = surface_distance(surface_points(b, n, seed + 1), a)
    return 1e3 * 0.5 * (float(da.mean()) + float(db.mean()))


# symmetries are decided at the reconstruction's accuracy, and never finer than this (mm)
SYMMETRY_TOL_FLOOR_MM = 0.5


def write_alignment(
    object_dir: str | os.PathLike, true_mesh_path: str | os.PathLike, out: str | os.PathLike, seed: int = 0
) -> dict:
    """object_from_true.json for the evaluation: the alignment, its fitness, the aligned Chamfer
    distance, and the alignment under each rotation symmetry of the true shape, decided at the
    reconstruction's accuracy (its Chamfer distance; ``SYMMETRY_TOL_FLOOR_MM`` at least): poses the
    reconstruction cannot tell apart are not counted as rotation errors. ``any_rotation``: every
    rotation is a symmetry (a sphere; ``symmetry_group``), so no rotation is an error."""
    mesh = trimesh.load(Path(object_dir) / "mesh.obj", force="mesh")
    true = trimesh.load(true_mesh_path, force="mesh")
    T, fit = align_to_true(mesh, true, seed=seed)
    aligned = true.copy()
    aligned.apply_transform(T)
    chamfer = chamfer_mm(mesh, aligned, seed=seed)
    tol = max(SYMMETRY_TOL_FLOOR_MM, chamfer)
    sym, any_rotation = symmetry_group(true, tol_mm=tol, seed=seed)
    if any_rotation and not symmetry_group(true, tol_mm=SYMMETRY_TOL_FLOOR_MM, seed=seed)[1]:
        # every rotation only at a poor reconstruction's tolerance (a lying cylinder at 15 mm): the
        # shape is no sphere, so its rotation is not undefined; the grid's symmetries at that tolerance
        sym = symmetry_group(true, tol_mm=tol, seed=seed, any_rotation=False)[0]
        any_rotation = False
    res = {
        "object_from_true": T.tolist(),
        "fitness": fit,
        "chamfer_mm": chamfer,
        "symmetries": len(sym),
        "any_rotation": any_rotation,
        "symmetry_tol_mm": tol,
        "object_from_true_symmetric": (T @ sym).tolist(),
    }
    write_json(Path(out), res)
    return res


def relative_motion_error(
    world_from_track: np.ndarray,
    world_from_true: np.ndarray,
    point: np.ndarray,
    valid: np.ndarray | None = None,
) -> np.ndarray:
    """Per-frame error (m, (T,)) of a capture's tracked object *motion*, with no object model or
    alignment: a tracker's own object frame differs from the true mesh's by a constant transform X
    (W_track = W_true @ X), so the motion since a reference frame r, W(t) W(r)^-1, is the same for
    both when the tracking is right. Measured where each motion takes ``point`` (true object frame,
    e.g. the mesh's centre; placed at frame r), r = the first ``valid`` frame (default: every frame
    finite); frames before r are NaN. Used to measure every capture, training captures included, which
    have no canonical alignment of their own."""
    Wt = np.asarray(world_from_track, float)
    Wg = np.asarray(world_from_true, float)
    ok = np.isfinite(Wt).all(axis=(1, 2)) if valid is None else np.asarray(valid, bool)
    err = np.full(len(Wt), np.nan)
    if not ok.any():
        return err
    r = int(np.argmax(ok))
    mt = Wt[r:] @ np.linalg.inv(Wt[r])
    mg = Wg[r:] @ np.linalg.inv(Wg[r])
    p = Wg[r, :3, :3] @ np.asarray(point, float) + Wg[r, :3, 3]
    err[r:] = np.linalg.norm((mt[:, :3, :3] @ p + mt[:, :3, 3]) - (mg[:, :3, :3] @ p + mg[:, :3, 3]), axis=1)
    return err
