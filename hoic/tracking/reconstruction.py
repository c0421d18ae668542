"""Object reconstruction by TSDF fusion in the object's own frame, and mesh clean-up (Sec. 4.1).

``ObjectVolume`` wraps open3d's ``ScalableTSDFVolume`` (open3d 0.19.0 is pinned: 0.20's integrates
nothing, README "Requirements and pins"). Only object pixels are fused (the depth of everything else
is zeroed), with the extrinsic camera_from_object of the tracked pose, so the object's surface
accumulates while the object moves in the hand. ``clean_mesh`` turns the marching-cubes surface into
a simulator mesh: largest connected component, holes closed where trimesh can, decimated to a face
budget CoACD handles in seconds (Taubin smoothing first: sensor noise would otherwise read as
concavity to CoACD).
"""

from __future__ import annotations

import logging

import cv2
import numpy as np
import open3d as o3d
import trimesh

from hoic import geometry
from hoic.camera import to_pixels

log = logging.getLogger(__name__)

CARVE_MARGIN_M = 0.008  # how far behind a point a measured surface must lie to see through it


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


def support_planes(points: np.ndarray, planes: np.ndarray, rest_gap_m: float, *, max_angle_deg: float = 10.0,
                   min_share: float = 0.05) -> np.ndarray:
    """The table planes an object rested on, in its own frame: (k, 4) n . x + d = 0, n up, unit.

    ``planes`` (F, 4) is the table plane of each key frame in the object frame and ``points`` (N, 3)
    the object's observed surface. A frame rests on the table when the lowest surface point lies
    within ``rest_gap_m`` of its plane; resting frames are grouped by normal (within
    ``max_angle_deg``) and a group of at least ``min_share`` of the frames gives one plane (mean
    normal, median offset)."""
    planes = np.asarray(planes, float).reshape(-1, 4)
    if len(planes) == 0 or len(points) == 0 or rest_gap_m <= 0:
        return np.zeros((0, 4))
    low = (points @ planes[:, :3].T + planes[:, 3]).min(axis=0)
    rest = planes[np.abs(low) < rest_gap_m]
    cos = np.cos(np.radians(max_angle_deg))
    groups: list[list[np.ndarray]] = []
    for pl in rest:
        for g in groups:
            if g[0][:3] @ pl[:3] > cos:
                g.append(pl)
                break
        else:
            groups.append([pl])
    out = []
    c = points.mean(axis=0)  # each frame's plane offset along the mean normal is taken at the centre
    for g in groups:
        if len(g) < max(2, min_share * len(planes)):
            continue
        g = np.asarray(g)
        n = g[:, :3].mean(axis=0)
        n /= np.linalg.norm(n)
        out.append(np.append(n, np.median(g[:, :3] @ c + g[:, 3]) - n @ c))
    return np.asarray(out).reshape(-1, 4)


class CarvedVolume:
    """Dense TSDF with free-space carving over a box of the object frame (the object stage's fusion).

    The tracker's TSDF sees object pixels only, so whatever the camera never saw of the object (its
    underside, sides always covered by the hand) stays open, and truncation bands at grazing views
    leave flares. Here each voxel also counts the key frames that see *through* it (a measured
    surface more than ``carve_margin_m`` behind it: free space) and those that see an
    object surface in front of it (hidden). At extraction a voxel is free when enough frames saw
    through it, compared with those it was hidden in or measured on (a few badly tracked frames must
    not carve the object's inside, nor a surface measured in many more frames: fingers over a mug's
    rim, seen through it in a few frames, cut a notch into the rim that 40 frames had measured);
    else it keeps its TSDF where the object's surface was measured; else it is inside when it lies
    inside the convex hull of the observed surface and was hidden behind the object in some frames.
    The mesh thus closes where the object was never seen (a box's underside) without growing into
    space the hand always covered, while observed free space keeps concavities (the inside of a
    banana's curve, of a cup) open.

    The table is solid: a voxel that lies below the table plane (``table``: the plane in the camera
    frame) in half the key frames is outside the object, and so is one without a measured surface
    that lies below it in 30 % of them (a share, not any frame: mis-tracked frames put the object's
    top or a banana's curved ends under the table; with 10 % the demo banana lost a third of its
    volume). Without this the never-seen underside of an
    object resting on the table (whose lowest pixels segmentation gives to the table) closes as a
    slab that reaches into the table (15 mm on the demo box), which the simulator then pushes out.

    Args:
        lo, hi: (3,) corners of the box (object frame, m); voxel_m, sdf_trunc_m as ``ObjectVolume``;
        carve_margin_m: how far in front of a measured surface a voxel must be to count as seen
            through (beyond pose and depth noise).
        table_margin_m: how far below the table plane a voxel must be to count as below it.
        edge_px: pixels this close to the object's mask are no evidence of free space (a voxel at the
            object's edge projects, rounded, beside the mask about half the time: counted as seen
            through, the edges would be carved away all round); an object pixel sees through a
            voxel only if no pixel this close is nearer than the margin (depth edges in the mask).
        support: (k, 4) planes n . x + d = 0 of the object frame that the object rested on
            (``support_planes``): the observed surface projected onto each joins its convex hull, so
            an underside never seen closes down to the table it stood on, not at the hull's chord.
    """

    def __init__(self, lo: np.ndarray, hi: np.ndarray, *, voxel_m: float = 0.002, sdf_trunc_m: float = 0.005,
                 carve_margin_m: float = CARVE_MARGIN_M, table_margin_m: float = 0.001,
                 support: np.ndarray | None = None, edge_px: int = 0):
        import open3d.core as o3c

        self.voxel, self.trunc, self.margin = float(voxel_m), float(sdf_trunc_m), float(carve_margin_m)
        self.table_margin = float(table_margin_m)
        self.edge_px = int(edge_px)
        self.support = np.zeros((0, 4)) if support is None else np.asarray(support, float).reshape(-1, 4)
        block = 8 * self.voxel
        bmin = np.floor(np.asarray(lo) / block).astype(int)
        bmax = np.ceil(np.asarray(hi) / block).astype(int)
        axes = [np.arange(a, b) for a, b in zip(bmin, bmax, strict=True)]
        keys = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3).astype(np.int32)
        self.grid = o3d.t.geometry.VoxelBlockGrid(
            attr_names=("tsdf", "weight"), attr_dtypes=(o3c.float32, o3c.float32), attr_channels=((1), (1)),
            voxel_size=self.voxel, block_resolution=8, block_count=len(keys) + 8, device=o3c.Device("CPU:0"))
        hm = self.grid.hashmap()
        hm.activate(o3c.Tensor(keys))
        buf, _ = hm.find(o3c.Tensor(keys))
        coords, index = self.grid.voxel_coordinates_and_flattened_indices(buf.to(o3c.int32))
        self.points = coords.numpy().astype(np.float64)  # (N, 3) voxel positions, object frame
        self.index = index.numpy()
        n = len(self.points)
        self.tsdf = np.zeros(n, np.float32)  # running mean over surface measurements
        self.weight = np.zeros(n, np.float32)
        self.seen_through = np.zeros(n, np.float32)
        self.hidden = np.zeros(n, np.float32)
        self.below_table = np.zeros(n, np.float32)
        self.frames = 0

    def integrate(self, depth: np.ndarray, mask: np.ndarray, K: np.ndarray,
                  camera_from_object: np.ndarray, table: np.ndarray | None = None) -> None:
        """One key frame: depth (H, W) m of every pixel (0 = none), mask (H, W) its object pixels;
        ``table`` (4,) the table plane n . x + d = 0 in the camera frame, n pointing up (optional)."""
        T = np.asarray(camera_from_object, float)
        c = self.points @ T[:3, :3].T + T[:3, 3]
        if table is not None:
            pl = np.asarray(table, float)
            self.below_table[c @ pl[:3] + pl[3] < -self.table_margin] += 1.0
        idx, u, v = _in_view(c, K, depth.shape)
        z = c[idx, 2]
        D = depth[v, u]
        M = mask[v, u]
        sdf = D - z
        valid = D > 0
        surf = M & valid & (np.abs(sdf) < self.trunc)
        i = idx[surf]
        wgt = self.weight[i]
        self.tsdf[i] = (self.tsdf[i] * wgt + sdf[surf] / self.trunc) / (wgt + 1.0)
        self.weight[i] = wgt + 1.0
        self.seen_through[idx[_sees_through(depth, mask, u, v, z, self.margin, self.edge_px)]] += 1.0
        self.hidden[idx[M & valid & (sdf < -self.trunc)]] += 1.0
        self.frames += 1

    def field(self, min_weight: float = 2.0, min_seen_through: float = 2.0,
              hidden_ratio: float = 0.25, below_table_share: float = 0.3) -> np.ndarray:
        """The decided signed field (N,), negative inside (see the class docstring)."""
        from scipy.spatial import ConvexHull

        surf = self.weight >= min_weight
        pts = self._largest_cluster(self.points[surf & (np.abs(self.tsdf) < 0.5)])
        if len(pts) < 10:
            raise ValueError("too few observed surface voxels to build a mesh")
        if len(self.support):  # the observed surface extruded onto the planes it rested on
            pts = np.vstack([pts] + [geometry.project_to_plane(pts, pl) for pl in self.support])
        eq = ConvexHull(pts).equations
        inside_hull = np.all(self.points @ eq[:, :3].T + eq[:, 3] <= 0.5 * self.voxel, axis=1)
        against = self.hidden + self.weight  # frames whose object surface lay at or in front of the voxel
        free = (self.seen_through >= min_seen_through) & (self.seen_through >= hidden_ratio * against)
        # a voxel under the table in most key frames is outside whatever was measured there (the
        # slab of a box resting most of the time); one without a measured surface needs only a
        # share (mis-tracked frames put measured parts, a banana's curved ends, under the table)
        below = self.below_table
        free |= below >= max(min_weight, 0.5 * self.frames)
        free |= ~surf & (below >= max(min_weight, below_table_share * self.frames))
        inside = inside_hull & (self.hidden >= min_weight)  # never measured: behind the object, in its hull
        return np.where(free, 1.0, np.where(surf, self.tsdf, np.where(inside, -1.0, 1.0))).astype(np.float32)

    def measured(self, pts: np.ndarray, min_frames: int) -> np.ndarray:
        """Whether points (N, 3), object frame, lie at a voxel whose surface was measured in at
        least ``min_frames`` key frames (its TSDF weight)."""
        from scipy.spatial import cKDTree

        _, j = cKDTree(self.points).query(np.asarray(pts, float))
        return self.weight[j] >= min_frames

    def _largest_cluster(self, pts: np.ndarray) -> np.ndarray:
        """The largest 26-connected cluster of voxel positions: stray surface specks (a few
        mis-segmented or mis-posed pixels) must not widen the hull."""
        from scipy import ndimage

        if len(pts) == 0:
            return pts
        ijk = np.round((pts - pts.min(axis=0)) / self.voxel).astype(int)
        occ = np.zeros(ijk.max(axis=0) + 1, bool)
        occ[tuple(ijk.T)] = True
        lab, n = ndimage.label(occ, structure=np.ones((3, 3, 3)))
        if n <= 1:
            return pts
        sizes = np.bincount(lab[tuple(ijk.T)])
        sizes[0] = 0
        return pts[lab[tuple(ijk.T)] == np.argmax(sizes)]

    def mesh(self) -> trimesh.Trimesh:
        """Marching cubes (open3d) of ``field``: a closed surface."""
        ts = self.grid.attribute("tsdf").reshape((-1,)).numpy()
        wt = self.grid.attribute("weight").reshape((-1,)).numpy()
        ts[self.index] = self.field()
        wt[self.index] = 1.0
        m = self.grid.extract_triangle_mesh(weight_threshold=0.5).to_legacy()
        return trimesh.Trimesh(np.asarray(m.vertices), np.asarray(m.triangles), process=True)


def _in_view(c: np.ndarray, K: np.ndarray, shape: tuple[int, int]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (N, 3) of the camera frame that project, rounded, into an image of ``shape``: their
    indices and pixel columns and rows."""
    h, w = shape
    ok = c[:, 2] > 1e-3
    u, v = np.round(np.nan_to_num(to_pixels(c, K), nan=-1.0)).astype(np.int64).T  # NaN: behind
    ok &= (u >= 0) & (u < w) & (v >= 0) & (v < h)
    idx = np.flatnonzero(ok)
    return idx, u[idx], v[idx]


def _sees_through(depth: np.ndarray, mask: np.ndarray, u: np.ndarray, v: np.ndarray, z: np.ndarray,
                  margin: float, edge_px: int) -> np.ndarray:
    """Whether a frame sees through points at depth z (m) that project onto pixels (u, v): its
    measured surface there lies more than ``margin`` behind them (free space), at a non-object pixel
    farther than ``edge_px`` from the object's mask, or at an object pixel with no pixel that close
    nearer (``CarvedVolume``)."""
    D = depth[v, u]
    M = mask[v, u]
    valid = D > 0
    free = ~M
    # an object pixel sees through the voxels well in front of its surface too (a cup's inside,
    # in front of its far wall), but only where no pixel beside it is nearer: at a depth edge
    # inside the mask (the rim before the far wall) a rim voxel rounds onto the far pixel
    nearest = D
    if edge_px > 0:
        k = np.ones((2 * edge_px + 1,) * 2, np.uint8)
        near = cv2.dilate(mask.astype(np.uint8), k).astype(bool)
        free = ~near[v, u]
        nearest = cv2.erode(np.where(depth > 0, depth, np.inf).astype(np.float32), k)[v, u]
    return (free & valid & (D - z > margin)) | (M & valid & (nearest - z > margin))


def seen_through_share(points: np.ndarray, depth: np.ndarray, mask: np.ndarray, K: np.ndarray,
                       camera_from_object: np.ndarray, *, margin_m: float = CARVE_MARGIN_M,
                       edge_px: int = 0) -> float:
    """The share of an object's surface points (N, 3), object frame, that a key frame at
    ``camera_from_object`` sees through (``_sees_through``), of those in its view. At the right
    pose it is the few edge points that round beside the mask; at a wrong one the parts of the
    surface that stand where the frame saw the table (a mug's handle at a spin the tracker got
    wrong, while its body still fits the depth)."""
    T = np.asarray(camera_from_object, float)
    c = np.asarray(points, float) @ T[:3, :3].T + T[:3, 3]
    idx, u, v = _in_view(c, K, depth.shape)
    if len(idx) == 0:
        return 1.0
    return float(np.mean(_sees_through(depth, mask, u, v, c[idx, 2], margin_m, edge_px)))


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
