"""One canonical frame and mesh per object from all of its captures (Sec. 4.1, object model).

Each capture was tracked in its own object frame (``object_tracker``: origin at the first visible
points, world-aligned axes). ``build_object``:

1. registers every capture's own TSDF surface to each of a few candidate references
   (``register_clouds``: FPFH + RANSAC and principal-axis candidates, each refined by
   point-to-plane ICP; the best fit wins) and keeps the reference most captures agree with
   (``choose_reference``); captures registering worse than ``min_registration_fitness`` are
   left out of the fusion;
2. fuses the object pixels of all captures' key frames into one TSDF in the reference frame, whose
   surface puts the canonical frame on the object's principal axes with the origin at its
   bounding-box centre (``principal_frame``);
3. fuses the key frames again in the canonical frame with free-space carving
   (``reconstruction.CarvedVolume``: closed where the object was never seen), leaves out the key
   frames that see through the carved model's measured surface (a wrong tracked pose that still
   fits the depth) and carves again without them, cleans the mesh
   (``reconstruction.clean_mesh``), re-centres the frame on it and re-registers each capture's
   surface to the final mesh by ICP;
4. builds the CoACD collision model inside the mesh and the object MJCF
   (``hoic.object.model``), with ``frames.json`` (canonical_from_local per capture) beside it.

``write_kinematic`` then expresses a capture's object trajectory in the canonical frame.
"""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

import numpy as np
import open3d as o3d
import trimesh
from scipy.spatial import cKDTree

from hoic import geometry
from hoic.camera import from_pixels
from hoic.capture import CaptureError, save_npz
from hoic.object import model as object_model
from hoic.tracking.reconstruction import (
    CarvedVolume,
    ObjectVolume,
    clean_mesh,
    decimate,
    largest_component,
    seen_through_share,
    support_planes,
)
from hoic.tracking.segmentation import table_plane_from_world

log = logging.getLogger(__name__)


# ------------------------------------------------------------------------------------ registration
def downsampled_cloud(points: np.ndarray, normals: np.ndarray | None,
                      voxel: float) -> o3d.geometry.PointCloud:
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, float)))
    if normals is not None and len(normals) == len(points):
        pc.normals = o3d.utility.Vector3dVector(np.asarray(normals, float))
    pc = pc.voxel_down_sample(voxel)
    if not pc.has_normals():
        pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * voxel, max_nn=30))
    return pc


def principal_axis_frames(pts: np.ndarray) -> list[np.ndarray]:
    """Candidate frames (4, 4) from principal axes: the 4 proper sign choices of the eigenvectors."""
    c = pts.mean(axis=0)
    _, V = np.linalg.eigh(np.cov((pts - c).T))
    out = []
    for sx in (1, -1):
        for sy in (1, -1):
            R = V * np.array([sx, sy, 1.0])
            if np.linalg.det(R) < 0:
                R[:, 2] *= -1
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, c
            out.append(T)
    return out


def register_clouds(src_pts: np.ndarray, tgt_pts: np.ndarray, **kw) -> tuple[np.ndarray, float, float]:
    """Rigid transform tgt_from_src (4, 4) aligning two surfaces of the same object, with the ICP
    fitness (share of source points with a target point within 2 voxels) and inlier RMSE (m): of
    ``registration_candidates`` (whose keyword arguments ``kw`` are), the one with the highest
    fitness (then lowest RMSE)."""
    best = (np.eye(4), -1.0, np.inf)
    for T, fit, rmse in registration_candidates(src_pts, tgt_pts, **kw):
        if (round(fit, 3), -rmse) > (round(best[1], 3), -best[2]):
            best = (T, fit, rmse)
    return best


def registration_candidates(
    src_pts: np.ndarray,
    tgt_pts: np.ndarray,
    *,
    src_normals: np.ndarray | None = None,
    tgt_normals: np.ndarray | None = None,
    voxel_m: float = 0.004,
    seed: int = 0,
    ransac_trials: int = 4,
) -> list[tuple[np.ndarray, float, float]]:
    """Candidate alignments tgt_from_src (4, 4) with their ICP fitness and inlier RMSE (m): FPFH
    feature matching with RANSAC (``ransac_trials`` seeds) and the 4 x 4 pairings of principal-axis
    frames, each refined by point-to-plane ICP (4 then 2 voxels). Deterministic for a given seed."""
    reg = o3d.pipelines.registration
    src = downsampled_cloud(src_pts, src_normals, voxel_m)
    tgt = downsampled_cloud(tgt_pts, tgt_normals, voxel_m)
    if len(src.points) < 10 or len(tgt.points) < 10:
        raise ValueError("too few points to register")
    feat = o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel_m, max_nn=100)
    f_src = reg.compute_fpfh_feature(src, feat)
    f_tgt = reg.compute_fpfh_feature(tgt, feat)
    cands = []
    for k in range(ransac_trials):
        o3d.utility.random.seed(seed + k)
        r = reg.registration_ransac_based_on_feature_matching(
            src,
            tgt,
            f_src,
            f_tgt,
            True,
            3 * voxel_m,
            reg.TransformationEstimationPointToPoint(False),
            3,
            [
                reg.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                reg.CorrespondenceCheckerBasedOnDistance(3 * voxel_m),
            ],
            reg.RANSACConvergenceCriteria(20000, 0.999),
        )
        cands.append(np.asarray(r.transformation))
    s_pts, t_pts = np.asarray(src.points), np.asarray(tgt.points)
    for Fs in principal_axis_frames(s_pts):
        for Ft in principal_axis_frames(t_pts):
            cands.append(Ft @ np.linalg.inv(Fs))
    out = []
    for T0 in cands:
        r = reg.registration_icp(
            src,
            tgt,
            4 * voxel_m,
            T0,
            reg.TransformationEstimationPointToPlane(),
            reg.ICPConvergenceCriteria(max_iteration=30),
        )
        r = reg.registration_icp(
            src,
            tgt,
            2 * voxel_m,
            r.transformation,
            reg.TransformationEstimationPointToPlane(),
            reg.ICPConvergenceCriteria(max_iteration=30),
        )
        out.append((np.asarray(r.transformation), float(r.fitness), float(r.inlier_rmse)))
    return out


def choose_reference(
    fusions: dict[str, dict],
    min_fitness: float,
    candidates: int,
    voxel_m: float,
    seed: int,
    name: str = "",
) -> tuple[str, dict[str, np.ndarray], dict[str, float]]:
    """The capture the others register to best, with each capture's ref_from_local and fitness.

    A capture's own TSDF surface is wrong where its tracker slid for a stretch (the fused side
    then belongs to a wrong pose), and such a surface can hold the most points: as the reference
    it put the others' registrations 10-20 degrees off. So the ``candidates`` captures with the
    largest surfaces are each tried as the reference, and the one that the most other captures
    register to with fitness >= ``min_fitness`` wins (then the highest total fitness). Each
    candidate costs one registration per other capture."""
    names = sorted(fusions, key=lambda c: -len(fusions[c]["cloud_points"]))
    best = None
    for ref in names[: max(1, candidates)]:
        T_ref, fit = {ref: np.eye(4)}, {ref: 1.0}
        for c in names:
            if c == ref:
                continue
            T, f, rmse = register_clouds(
                fusions[c]["cloud_points"],
                fusions[ref]["cloud_points"],
                src_normals=fusions[c]["cloud_normals"],
                tgt_normals=fusions[ref]["cloud_normals"],
                voxel_m=voxel_m,
                seed=seed,
            )
            T_ref[c], fit[c] = T, f
            log.info("%s: %s -> %s registered, fitness %.2f, rmse %.1f mm", name, c, ref, f, rmse * 1e3)
        others = [f for c, f in fit.items() if c != ref]
        key = (sum(f >= min_fitness for f in others), round(sum(others), 3))
        log.info("%s: reference %s? %d of %d register at fitness >= %.2f", name, ref, key[0], len(others),
                 min_fitness)  # fmt: skip
        if best is None or key > best[0]:
            best = (key, ref, T_ref, fit)
    return best[1], best[2], best[3]


# --------------------------------------------------------------------------------------- the object
def surface_moments(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Exact centroid (3,) and covariance (3, 3) of the surface (area-weighted), from the triangles:
    int x dA = A (a + b + c) / 3, int x x^T dA = A / 12 (a a^T + b b^T + c c^T + s s^T), s = a + b + c."""
    tri = np.asarray(mesh.triangles)
    area = np.asarray(mesh.area_faces)
    s = tri.sum(axis=1)
    total = area.sum()
    c = (area[:, None] * s).sum(axis=0) / (3 * total)
    second = np.einsum("f,fvi,fvj->ij", area, tri, tri) + np.einsum("f,fi,fj->ij", area, s, s)
    second /= 12 * total
    return c, second - np.outer(c, c)


def principal_frame(mesh: trimesh.Trimesh) -> np.ndarray:
    """canonical_from_mesh (4, 4): axes = the surface's principal axes (x smallest spread, z largest),
    each signed so that the surface's third moment along it is >= 0 (deterministic), right-handed;
    origin = the bounding-box centre in those axes."""
    c, cov = surface_moments(mesh)
    _, V = np.linalg.eigh(cov)  # ascending: x, y, z
    pts = np.asarray(trimesh.sample.sample_surface_even(mesh, 20000, seed=0)[0])
    for k in range(3):
        if np.mean(((pts - c) @ V[:, k]) ** 3) < 0:
            V[:, k] *= -1
    if np.linalg.det(V) < 0:
        V[:, 1] *= -1
    R = V.T
    local = np.asarray(mesh.vertices) @ R.T
    centre = 0.5 * (local.min(axis=0) + local.max(axis=0))
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -centre
    return T


def _keyframe_error(depth: np.ndarray, mask: np.ndarray, K: np.ndarray, camera_from_canon: np.ndarray,
                    tree: cKDTree, n: int = 300) -> float:
    """Median distance (m) of a key frame's object points (at most n) to a surface (k-d tree of its
    points, canonical frame); inf without object pixels."""
    v, u = np.nonzero(mask & (depth > 0))
    if len(v) == 0:
        return np.inf
    step = max(1, len(v) // n)
    v, u = v[::step], u[::step]
    pc = from_pixels(u, v, depth[v, u] * 1e-3, K)
    return float(np.median(tree.query(geometry.transform_points(np.linalg.inv(camera_from_canon), pc))[0]))


def _table_in_camera(fusion: dict) -> np.ndarray | None:
    """The table plane (world z = 0, normal up) in the camera frame, (4,) n . x + d = 0; None for
    fusion files without world_from_camera."""
    if "world_from_camera" not in fusion:
        return None
    return table_plane_from_world(fusion["world_from_camera"])


def _load_fusion(path: Path) -> dict:
    try:
        with np.load(path) as z:
            f = {k: z[k] for k in z.files}
        track = Path(path).with_name("track.npz")
        if "world_from_camera" not in f and track.is_file():  # fusion files of an older tracker
            with np.load(track) as z:
                f["world_from_camera"] = z["world_from_camera"]
        return f
    except (OSError, ValueError, KeyError) as e:
        raise CaptureError([f"{path}: unreadable fusion file ({e})"]) from None


def build_object(
    fusion_files: dict[str, str | os.PathLike],
    meta: dict,
    out_dir: str | os.PathLike,
    *,
    seed: int = 0,
    voxel_m: float = 0.002,
    sdf_trunc_m: float = 0.005,
    max_faces: int = 4000,
    smooth_iterations: int = 20,
    coacd_max_faces: int = 1000,
    coacd_threshold_reconstructed: float = 0.05,
    coacd_time_limit_s: float = 30.0,
    registration_voxel_m: float = 0.004,
    min_registration_fitness: float = 0.85,
    reference_candidates: int = 4,
    keyframe_max_err_m: float = 0.004,
    coacd_threshold: float = 0.02,
    max_convex_hull: int = 16,
    max_ch_vertex: int = 48,
    shrink_mm: float = 1.5,
    convex_volume_ratio: float = 0.95,
    protrusion_quantile: float = 0.95,
    support_gap_m: float = 0.0,
    carve_edge_px: int = 0,
    keyframe_max_seen_through: float = 1.0,
    keyframe_min_measured: int = 5,
) -> dict:
    """Canonical mesh + collision model + MJCF of one object (module docstring) into ``out_dir``.

    Args:
        fusion_files: capture name -> its fusion.npz (``track_capture``).
        meta: the object's object.yaml (mass or density, name).
        Remaining keyword arguments: the ``object_model`` config section (``coacd_threshold`` is the
            true meshes' threshold, rule ground_truth_object; reconstructed ones use
            ``coacd_threshold_reconstructed``).
    Returns a summary with reconstruct_s and per-capture registration fitness."""
    t0 = time.perf_counter()
    fus = {c: _load_fusion(Path(p)) for c, p in sorted(fusion_files.items())}
    usable = {c: f for c, f in fus.items() if len(f["cloud_points"]) >= 50 and len(f["frames"]) > 0}
    if not usable:
        raise CaptureError(
            [
                f"{out_dir}: no capture of {meta['name']} has a reconstructed object surface "
                f"(all of {', '.join(fus)} lost the object)"
            ]
        )
    ref, ref_from_local, fitness = choose_reference(
        usable, min_registration_fitness, reference_candidates, registration_voxel_m, seed, meta["name"]
    )
    # 1) object pixels of every well-registered capture in one TSDF (reference frame): a first
    #    surface that fixes the canonical frame and the box the carved volume covers
    K = usable[ref]["K_proc"]
    h, w = usable[ref]["depth"].shape[1:]
    vol = ObjectVolume(K, w, h, voxel_m=voxel_m, sdf_trunc_m=sdf_trunc_m)
    fused = []
    for c, f in usable.items():
        if fitness[c] < min_registration_fitness:
            log.warning("%s: capture %s left out of the fusion (registration fitness %.2f < %.2f)",
                        meta["name"], c, fitness[c], min_registration_fitness)
            continue
        fused.append(c)
        local_from_ref = np.linalg.inv(ref_from_local[c])
        for d, m, cam_from_local in zip(f["depth"], f["mask"], f["camera_from_local"], strict=True):
            vol.integrate(np.where(m, d, 0).astype(np.float32) * 1e-3, cam_from_local @ local_from_ref)
    first = vol.mesh()
    if len(first.faces) == 0:
        raise CaptureError([f"{out_dir}: the fused TSDF of {meta['name']} is empty"])
    first = largest_component(first)
    canon_from_ref = principal_frame(first)
    first.apply_transform(canon_from_ref)
    # 2) all pixels around the object again, in the canonical frame, carving free space (closed mesh);
    #    key frames whose object pixels disagree with the first surface (a mis-tracked stretch of a
    #    capture) are left out, or they would carve through the object
    ref_from_canon = np.linalg.inv(canon_from_ref)
    tree = cKDTree(first.sample(20000, seed=seed))
    rejected, keyframes, kf_capture = {}, [], []
    for c in fused:
        f = usable[c]
        local_from_canon = np.linalg.inv(ref_from_local[c]) @ ref_from_canon
        rejected[c] = 0
        table = _table_in_camera(f)
        for d, m, cam_from_local in zip(f["depth"], f["mask"], f["camera_from_local"], strict=True):
            cam_from_canon = cam_from_local @ local_from_canon
            if _keyframe_error(d, m, K, cam_from_canon, tree) > keyframe_max_err_m:
                rejected[c] += 1
                continue
            keyframes.append((d, m, cam_from_canon, table))
            kf_capture.append(c)
        if rejected[c]:
            log.info("%s: %s: %d of %d key frames disagree with the fused surface, left out", meta["name"], c,
                     rejected[c], len(f["frames"]))
    # the table planes the object rested on (canonical frame): the never-seen underside reaches them
    tables = [geometry.plane_in_frame(t, T) for _, _, T, t in keyframes if t is not None]
    support = support_planes(np.asarray(first.vertices), np.asarray(tables).reshape(-1, 4), support_gap_m)
    lo, hi = first.bounds[0] - 0.01, first.bounds[1] + 0.01
    for pl in support:
        foot = geometry.project_to_plane(first.vertices, pl)
        lo, hi = np.minimum(lo, foot.min(axis=0) - 0.01), np.maximum(hi, foot.max(axis=0) + 0.01)
    if len(support):
        log.info("%s: rested on %d table plane(s) in the canonical frame", meta["name"], len(support))
    def carve(frames: list) -> CarvedVolume:
        vol = CarvedVolume(lo, hi, voxel_m=voxel_m, sdf_trunc_m=sdf_trunc_m, support=support,
                           edge_px=carve_edge_px)
        for d, m, cam_from_canon, table in frames:
            vol.integrate(d.astype(np.float64) * 1e-3, m, K, cam_from_canon, table)
        return vol

    carved = carve(keyframes)
    seen_through = {c: 0 for c in fused}
    # 2b) key frames that see through the carved model where they saw the table, at their tracked
    #     pose, carve again without them: a spin gone wrong while the body still fits the depth (a
    #     mug's handle hidden by the hand) puts the handle where the frame saw the table, passes
    #     the surface test above, and cuts the rim and handle
    if keyframe_max_seen_through < 1.0 and len(keyframes):
        try:
            pts = carved.mesh().sample(5000, seed=seed)
        except (ValueError, RuntimeError):  # nothing left to test against: the error below names it
            pts = np.zeros((0, 3))
        # only the model's measured surface is evidence against a frame: where the model was closed
        # without being seen (an underside at the hull), a frame that sees through it is right
        pts = pts[carved.measured(pts, min_frames=keyframe_min_measured)]
        if len(pts) >= 50:
            share = np.array([seen_through_share(pts, d * 1e-3, m, K, T, margin_m=carved.margin,
                                                 edge_px=carved.edge_px) for d, m, T, _ in keyframes])
            # an outlier among the fusion's key frames, too: with many captures the typical frame
            # sees through more (each capture is registered to the reference only to a millimetre)
            limit = max(keyframe_max_seen_through, 3.0 * float(np.median(share)))
            good = share <= limit  # at least the half at or below the median
            if not good.all():
                for c, g in zip(kf_capture, good, strict=True):
                    seen_through[c] += int(not g)
                log.info("%s: %d of %d key frames see through more than %.1f %% of the carved model, "
                         "left out", meta["name"], len(keyframes) - good.sum(), len(keyframes), 100 * limit)
                keyframes = [k for k, g in zip(keyframes, good, strict=True) if g]
                carved = carve(keyframes)
    n_frames = carved.frames
    try:
        mesh = clean_mesh(carved.mesh(), max_faces=max_faces, smooth_iterations=smooth_iterations)
    except (ValueError, RuntimeError):  # no surface left (open3d raises on an empty extraction)
        mesh = trimesh.Trimesh()
    kept = mesh.volume / first.convex_hull.volume if len(mesh.faces) and mesh.is_volume else 0.0
    if kept < 0.1:
        raise CaptureError([
            f"{out_dir}: free-space carving left {100 * kept:.0f} % of the fused surface's hull of "
            f"{meta['name']} ({n_frames} key frames of {', '.join(fused)}): the key frames see through "
            f"the object at their tracked poses, i.e. the tracking of these captures is wrong for most "
            f"of their length"
        ])  # fmt: skip
    recentre = principal_frame(mesh)  # the final mesh defines the canonical frame exactly
    mesh.apply_transform(recentre)
    canon_from_ref = recentre @ canon_from_ref
    # every capture (also those left out of the fusion) against the final mesh
    surf = mesh.sample(20000, return_index=False) if len(mesh.faces) else mesh.vertices
    canon_from_local, final_fit = {}, {}
    for c, f in usable.items():
        T0 = canon_from_ref @ ref_from_local[c]
        src = downsampled_cloud(f["cloud_points"], f["cloud_normals"], registration_voxel_m)
        tgt = downsampled_cloud(surf, None, registration_voxel_m)
        r = o3d.pipelines.registration.registration_icp(
            src,
            tgt,
            2 * registration_voxel_m,
            T0,
            o3d.pipelines.registration.TransformationEstimationPointToPlane(),
            o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=30),
        )
        canon_from_local[c], final_fit[c] = np.asarray(r.transformation), float(r.fitness)
    t_mesh = time.perf_counter() - t0
    # CoACD on a coarser copy, with the threshold for reconstructed surfaces (``coacd_threshold`` is the
    # one for true meshes, rule ground_truth_object): lower ones split on residual noise for minutes
    parts = object_model.convex_parts(
        decimate(mesh, coacd_max_faces), threshold=coacd_threshold_reconstructed,
        max_convex_hull=max_convex_hull, max_ch_vertex=max_ch_vertex, shrink_mm=shrink_mm, seed=seed,
        time_limit_s=coacd_time_limit_s, convex_volume_ratio=convex_volume_ratio,
        protrusion_quantile=protrusion_quantile,
    )
    frames = {
        "reference": ref,
        "rejected_key_frames": rejected,
        "seen_through_key_frames": seen_through,
        "canonical_from_local": {c: T.tolist() for c, T in canon_from_local.items()},
        "registration_fitness": final_fit,
        "fused_frames": n_frames,
        "fused_captures": fused,
        "lost_captures": sorted(set(fus) - set(usable)),
    }
    props = object_model.write_object_model(
        out_dir,
        meta["name"],
        mesh,
        parts,
        mass=meta.get("mass"),
        density=meta.get("density"),
        extra_files={"frames.json": json.dumps(frames, indent=1)},
    )
    summary = {
        "object": meta["name"],
        "reference": ref,
        "fused_frames": n_frames,
        "faces": len(mesh.faces),
        "watertight": bool(mesh.is_watertight),
        "parts": len(parts),
        "mass_g": props.mass * 1e3,
        "extents_mm": np.round(mesh.extents * 1e3, 1).tolist(),
        "mesh_s": t_mesh,
        "reconstruct_s": time.perf_counter() - t0,
        "registration_fitness": final_fit,
    }
    log.info("%s: object model: %s", meta["name"], summary)
    return summary


def read_frames(object_dir: str | os.PathLike) -> dict:
    p = Path(object_dir) / "frames.json"
    try:
        return json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CaptureError([f"{p}: unreadable ({e})"]) from None


def canonical_object_pose(object_pose_local: np.ndarray, local_from_canon: np.ndarray) -> np.ndarray:
    """Object poses (..., 7) world_from_local -> world_from_canonical, given local_from_canonical
    (4, 4), the inverse of the capture's ``canonical_from_local``: ``write_kinematic`` per capture
    and ``hoic live`` per frame."""
    return geometry.mat_to_pose(geometry.pose_to_mat(object_pose_local) @ local_from_canon)


def write_kinematic(
    track_npz: str | os.PathLike,
    frames_json_dir: str | os.PathLike,
    capture: str,
    out: str | os.PathLike,
    *,
    capture_dir: str | os.PathLike | None = None,
    refit: dict | None = None,
    seed: int = 0,
) -> dict:
    """kinematic.npz of one capture: the track with object_pose in the canonical object frame,
    refit to the object model (``frames_json_dir``/mesh.obj) from the raw capture ``capture_dir``
    when ``refit`` (config ``kinematic``) is enabled (``hoic.tracking.refit``).

    Keys: hand_pose (T, 26), object_pose (T, 7) (canonical mesh frame in world), fit_residual (T,),
    lost (T,) bool, timestamps (T,), fps, K (3, 3), width, height, world_from_camera (4, 4); also
    hand_lost, object_lost, object_hidden, object_fitness, world_estimated, track_fps."""
    with np.load(track_npz) as z:
        tr = {k: z[k] for k in z.files}
    frames = read_frames(frames_json_dir)
    lost_obj = capture not in frames["canonical_from_local"]
    if lost_obj:
        raise CaptureError(
            [
                f"{frames_json_dir}/frames.json: capture {capture!r} has no canonical frame "
                f"(its object surface could not be reconstructed)"
            ]
        )
    local_from_canon = np.linalg.inv(np.asarray(frames["canonical_from_local"][capture], float))
    per_frame = ("object_pose_local", "object_mask_bits", "process_shape", "process_stride")
    out_arrays = {k: v for k, v in tr.items() if k not in per_frame}
    out_arrays["object_pose"] = canonical_object_pose(tr["object_pose_local"], local_from_canon)
    summary = {"capture": capture, "frames": len(tr["hand_pose"]), "lost_pct": 100 * float(tr["lost"].mean())}
    opts = dict(refit or {})
    if opts.pop("enabled", False):
        from hoic.tracking.refit import refit_capture

        if "object_mask_bits" not in tr:
            raise CaptureError([f"{track_npz}: no object masks (object_mask_bits) to refit the poses from; "
                                f"it was made by an older tracker: track the capture again"])
        if capture_dir is None:
            raise ValueError("write_kinematic: refit needs the raw capture (capture_dir)")
        out_arrays["object_pose"], s = refit_capture(
            tr, out_arrays["object_pose"], mesh_from_dir(frames_json_dir), capture_dir, seed=seed, **opts
        )
        summary.update(s)
    save_npz(out, **out_arrays)
    return summary


def mesh_from_dir(object_dir: str | os.PathLike) -> trimesh.Trimesh:
    return trimesh.load(Path(object_dir) / "mesh.obj", force="mesh")
