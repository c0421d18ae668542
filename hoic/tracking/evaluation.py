"""Evaluation-only helpers of the tracking stage: alignment of the reconstructed object to the true
mesh, and mesh distances. Ground truth enters here and nowhere in the tracker.

``object_from_true`` (4, 4) maps true-mesh coordinates into the canonical (reconstructed) object
frame, x_obj = object_from_true @ x_true, as ``hoic.metrics.object_pose_errors`` expects it; it is
found by registering the true mesh's surface to the reconstructed one (``register_clouds``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import trimesh

from hoic.capture import write_json
from hoic.tracking.canonical import register_clouds


def surface_points(mesh: trimesh.Trimesh, n: int, seed: int = 0) -> np.ndarray:
    """n points sampled uniformly on the surface (reproducible)."""
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(pts)


def align_to_true(
    mesh: trimesh.Trimesh, true_mesh: trimesh.Trimesh, *, voxel_m: float = 0.003, seed: int = 0
) -> tuple[np.ndarray, float]:
    """object_from_true (4, 4) and the registration fitness."""
    src = surface_points(true_mesh, 20000, seed)
    tgt = surface_points(mesh, 20000, seed + 1)
    T, fit, _ = register_clouds(src, tgt, voxel_m=voxel_m, seed=seed)
    return T, fit


def surface_distance(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Unsigned distance (m) of points (N, 3) to a triangle mesh's surface (open3d ray casting)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    tm = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices, float)),
                                   o3d.utility.Vector3iVector(np.asarray(mesh.faces, np.int32)))
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(tm))
    return scene.compute_distance(o3d.core.Tensor(np.asarray(points, np.float32))).numpy()


def chamfer_mm(a: trimesh.Trimesh, b: trimesh.Trimesh, n: int = 20000, seed: int = 0) -> float:
    """Symmetric Chamfer distance, mm: the mean of both directions' mean distance from points sampled
    on one surface to the other surface (exact point-to-triangle distances, no sampling floor)."""
    da = surface_distance(surface_points(a, n, seed), b)
    db = surface_distance(surface_points(b, n, seed + 1), a)
    return 1e3 * 0.5 * (float(da.mean()) + float(db.mean()))


def write_alignment(
    object_dir: str | os.PathLike, true_mesh_path: str | os.PathLike, out: str | os.PathLike, seed: int = 0
) -> dict:
    """object_from_true.json for the evaluation (with fitness and the aligned Chamfer distance)."""
    mesh = trimesh.load(Path(object_dir) / "mesh.obj", force="mesh")
    true = trimesh.load(true_mesh_path, force="mesh")
    T, fit = align_to_true(mesh, true, seed=seed)
    aligned = true.copy()
    aligned.apply_transform(T)
    res = {"object_from_true": T.tolist(), "fitness": fit, "chamfer_mm": chamfer_mm(mesh, aligned, seed=seed)}
    write_json(Path(out), res)
    return res


def read_alignment(path: str | os.PathLike) -> np.ndarray:
    return np.asarray(json.loads(Path(path).read_text())["object_from_true"], float)
