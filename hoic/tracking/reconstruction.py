"""Object reconstruction by TSDF fusion in the object's own frame, and mesh clean-up (Sec. 4.1).

``ObjectVolume`` wraps open3d's ``ScalableTSDFVolume`` (open3d 0.19.0 is pinned: 0.20's integrates
nothing, README "pins"). Only object pixels are fused (the depth of everything else is zeroed), with
the extrinsic camera_from_object of the tracked pose, so the object's surface accumulates while the
object moves in the hand. ``clean_mesh`` turns the marching-cubes surface into a simulator mesh:
largest connected component, holes closed where trimesh can, decimated to a face budget CoACD handles
in seconds (Taubin smoothing first: sensor noise would otherwise read as concavity to CoACD).
"""

from __future__ import annotations

import logging

import numpy as np
import open3d as o3d
import trimesh

log = logging.getLogger(__name__)


class ObjectVolume:
    """TSDF of one object in its object frame.

    Args:
        K: (3, 3) intrinsics of the depth images it is given; width, height their size.
        voxel_m: voxel edge (m); sdf_trunc_m: truncation distance (m).
    """

    def __init__(
        self, K: np.ndarray, width: int, height: int, *, voxel_m: float = 0.002, sdf_trunc_m: float = 0.005
    ):
        self.intrinsic = o3d.camera.PinholeCameraIntrinsic(
            int(width), int(height), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
        )
        self.volume = o3d.pipelines.integration.ScalableTSDFVolume(
            voxel_length=voxel_m,
            sdf_trunc=sdf_trunc_m,
            color_type=o3d.pipelines.integration.TSDFVolumeColorType.NoColor,
        )
        self._color = o3d.geometry.Image(np.zeros((int(height), int(width), 3), np.uint8))
        self.voxel = voxel_m
        self.frames = 0

    def integrate(self, depth: np.ndarray, camera_from_object: np.ndarray) -> None:
        """Fuse one depth image (H, W) metres, 0 = skip (non-object pixels must be 0)."""
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            self._color,
            o3d.geometry.Image(np.ascontiguousarray(depth, np.float32)),
            depth_scale=1.0,
            depth_trunc=10.0,
            convert_rgb_to_intensity=False,
        )
        self.volume.integrate(rgbd, self.intrinsic, np.asarray(camera_from_object, float))
        self.frames += 1

    def point_cloud(self) -> o3d.geometry.PointCloud:
        """Zero-crossing points with normals (object frame)."""
        return self.volume.extract_point_cloud()

    def mesh(self) -> trimesh.Trimesh:
        m = self.volume.extract_triangle_mesh()
        return trimesh.Trimesh(np.asarray(m.vertices), np.asarray(m.triangles), process=True)


def largest_component(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The connected component with the most faces (TSDF fusion leaves specks of mis-segmented
    pixels around the object)."""
    parts = mesh.split(only_watertight=False)
    if len(parts) == 0:
        raise ValueError("mesh has no faces")
    return max(parts, key=lambda p: len(p.faces))


def _o3d_mesh(mesh: trimesh.Trimesh) -> o3d.geometry.TriangleMesh:
    v, f = o3d.utility.Vector3dVector(mesh.vertices), o3d.utility.Vector3iVector(mesh.faces)
    return o3d.geometry.TriangleMesh(v, f)


def decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """Quadric decimation (open3d) down to ``max_faces``; unchanged if already smaller."""
    if len(mesh.faces) <= max_faces:
        return mesh
    om = _o3d_mesh(mesh).simplify_quadric_decimation(target_number_of_triangles=int(max_faces))
    om.remove_degenerate_triangles()
    om.remove_duplicated_vertices()
    om.remove_unreferenced_vertices()
    return trimesh.Trimesh(np.asarray(om.vertices), np.asarray(om.triangles), process=True)


def boundary_loops(faces: np.ndarray) -> list[list[int]]:
    """Simple closed loops of boundary edges (edges of one face only), each in the direction the
    faces traverse them. A loop that passes a vertex twice (two holes touching at a vertex) is
    split there into simple loops, so that closing each one keeps the mesh manifold."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    bnd = e[cnt[inv.ravel()] == 1]
    nxt: dict[int, list[int]] = {}
    for a, b in bnd:
        nxt.setdefault(int(a), []).append(int(b))
    loops = []
    while nxt:
        v = next(iter(nxt))
        path, where = [v], {v: 0}
        while True:
            outs = nxt.get(v)
            if not outs:  # an open chain (not a hole boundary): dropped
                break
            w = outs.pop()
            if not outs:
                del nxt[v]
            if w in where:  # closed a simple loop: cut it out, keep walking from w
                k = where[w]
                loop = path[k:]
                for u in loop[1:]:
                    del where[u]
                path = path[: k + 1]
                if len(loop) >= 3:
                    loops.append(loop)
                v = w
                if not nxt.get(v):
                    break
                continue
            where[w] = len(path)
            path.append(w)
            v = w
    return loops


def close_holes(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Close every boundary loop with a fan of triangles around the loop's centroid.

    The object's underside, pressed on the table during most of a capture, and spots the hand
    always covers are never observed, so the fused surface has holes there; a TSDF hole is
    bounded by a closed loop, and a fan closes it with the orientation of the surrounding faces."""
    loops = boundary_loops(np.asarray(mesh.faces))
    if not loops:
        return mesh
    v = [np.asarray(mesh.vertices)]
    f = [np.asarray(mesh.faces)]
    n = len(mesh.vertices)
    for loop in loops:
        ring = np.asarray(loop)
        v.append(np.asarray(mesh.vertices)[ring].mean(axis=0, keepdims=True))
        f.append(np.stack([np.roll(ring, -1), ring, np.full(len(ring), n)], axis=1))
        n += 1
    return trimesh.Trimesh(np.concatenate(v), np.concatenate(f), process=True)


def smooth(mesh: trimesh.Trimesh, iterations: int) -> trimesh.Trimesh:
    """Taubin smoothing (open3d): removes sensor noise without the shrinkage of Laplacian smoothing."""
    if iterations <= 0:
        return mesh
    om = _o3d_mesh(mesh).filter_smooth_taubin(number_of_iterations=int(iterations))
    # process=False: merging vertices that smoothing moved together would make edges non-manifold
    return trimesh.Trimesh(np.asarray(om.vertices), np.asarray(om.triangles), process=False)


def clean_mesh(mesh: trimesh.Trimesh, max_faces: int = 4000, smooth_iterations: int = 0) -> trimesh.Trimesh:
    """Largest component -> Taubin-smoothed -> decimated -> holes closed -> outward normals."""
    m = largest_component(mesh)
    m.merge_vertices()
    m.update_faces(m.nondegenerate_faces())
    m.remove_unreferenced_vertices()
    m = smooth(m, smooth_iterations)
    m = decimate(m, max_faces)
    m = largest_component(m)
    m = close_holes(m)
    trimesh.repair.fix_normals(m)
    if m.is_watertight and m.volume < 0:
        m.invert()
    log.info(
        "clean mesh: %d faces, watertight=%s, extents %s mm",
        len(m.faces),
        m.is_watertight,
        np.round(m.extents * 1e3, 1),
    )
    return m
