"""TSDF fusion in the object frame reproduces a known shape; mesh clean-up closes and decimates."""

from __future__ import annotations

import numpy as np
import trimesh
from clips import BOX_RGB, camera

from hoic import geometry
from hoic.synth.objects import make_mesh
from hoic.testing import shapes
from hoic.testing.render import SceneRenderer, add_sensor_noise
from hoic.tracking.reconstruction import ObjectVolume, boundary_loops, clean_mesh, close_holes, decimate


def signed_distance(mesh, points):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.t.geometry.TriangleMesh.from_legacy(
            o3d.geometry.TriangleMesh(
                o3d.utility.Vector3dVector(mesh.vertices), o3d.utility.Vector3iVector(mesh.faces)
            )
        )
    )
    return scene.compute_signed_distance(o3d.core.Tensor(np.asarray(points, np.float32))).numpy()


def test_tsdf_of_turning_box_reproduces_its_dimensions():
    ext = np.array([39.0, 61.0, 106.0])
    intr = camera()
    r = SceneRenderer(intr, make_mesh("box", ext), object_rgb=BOX_RGB)
    K = intr.K.copy()
    K[:2] /= 2
    vol = ObjectVolume(K, 320, 240)
    rng = np.random.default_rng(0)
    cam_from_world = np.linalg.inv(intr.world_from_camera)
    for i in range(24):  # a full turn on the table, 15 degrees a frame
        T = np.eye(4)
        T[:3, :3] = geometry.rotvec_to_mat(np.array([0.0, 0.0, np.radians(15 * i)]))
        T[:3, 3] = [0.0, 0.0, ext[2] / 2e3]
        f = r.render(None, geometry.mat_to_pose(T))
        d = np.where(f.object, add_sensor_noise(f.depth, rng), 0.0)[::2, ::2]
        vol.integrate(d, cam_from_world @ T)
    r.close()
    raw = vol.mesh()
    # the fused surface lies on the true one (object frame = the box's own frame here)
    d = np.abs(signed_distance(make_mesh("box", ext), raw.sample(5000, seed=0)))
    assert np.median(d) < 0.0005 and np.percentile(d, 95) < 0.002
    # robust extents (the TSDF leaves thin flares at box edges): x, y within 3 mm, top within 3 mm
    v = raw.vertices
    robust = np.percentile(v, 99.5, axis=0) - np.percentile(v, 0.5, axis=0)
    np.testing.assert_allclose(robust[:2] * 1e3, ext[:2], atol=3.0)
    assert abs(np.percentile(v[:, 2], 99.5) * 1e3 - ext[2] / 2) < 3.0
    mesh = clean_mesh(raw, max_faces=3000)
    assert mesh.is_watertight and len(mesh.faces) <= 3100
    assert abs(mesh.volume * 1e9 / np.prod(ext) - 1) < 0.1


def test_close_holes_makes_an_open_box_watertight():
    box = trimesh.creation.box(extents=(0.04, 0.06, 0.1)).subdivide().subdivide()
    top = box.triangles_center[:, 2] > 0.0499
    open_box = trimesh.Trimesh(box.vertices, box.faces[~top], process=True)
    assert not open_box.is_watertight and len(boundary_loops(open_box.faces)) == 1
    closed = close_holes(open_box)
    assert closed.is_watertight
    assert abs(closed.volume - 0.04 * 0.06 * 0.1) < 1e-9


def test_clean_mesh_keeps_largest_component_and_decimates():
    big = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    speck = trimesh.creation.icosphere(subdivisions=1, radius=0.003)
    speck.apply_translation([0.2, 0, 0])
    m = clean_mesh(trimesh.util.concatenate([big, speck]), max_faces=1000)
    assert len(m.faces) <= 1000 and m.is_watertight
    assert np.linalg.norm(m.bounds.mean(axis=0)) < 1e-3
    assert len(decimate(big, 50000).faces) == len(big.faces)


def test_carved_volume_closes_the_unseen_side_and_keeps_concavities():
    """A banana turning on the table, seen from above: its underside is never seen, the inside of
    its curve is. The carved fusion must be closed, on the true surface, with about its volume."""
    from hoic.tracking.reconstruction import CarvedVolume

    true = make_mesh("banana", (41, 73, 191))
    intr = camera()
    r = SceneRenderer(intr, true, object_rgb=BOX_RGB)
    K = intr.K.copy()
    K[:2] /= 2
    vol = CarvedVolume(true.bounds[0] - 0.01, true.bounds[1] + 0.01)
    rng = np.random.default_rng(0)
    cam_from_world = np.linalg.inv(intr.world_from_camera)
    for i in range(24):  # lying on its side (long axis horizontal), a full turn, 15 degrees a frame
        T = np.eye(4)
        T[:3, :3] = geometry.rotvec_to_mat(np.array([0.0, 0.0, np.radians(15 * i)])) @ geometry.rotvec_to_mat(
            np.array([np.pi / 2, 0.0, 0.0]))
        T[:3, 3] = [0.0, 0.0, 0.0365]
        f = r.render(None, geometry.mat_to_pose(T))
        d = add_sensor_noise(f.depth, rng)[::2, ::2]
        vol.integrate(d, f.object[::2, ::2], K, cam_from_world @ T)
    r.close()
    mesh = clean_mesh(vol.mesh(), max_faces=3000, smooth_iterations=10)
    assert mesh.is_watertight
    d = np.abs(signed_distance(true, mesh.sample(5000, seed=0)))
    assert np.median(d) < 0.001 and np.percentile(d, 90) < 0.004, (np.median(d), np.percentile(d, 90))
    assert abs(mesh.volume / true.volume - 1) < 0.2, mesh.volume / true.volume
    # the true surface, the inside of the curve included, is reproduced (a hull would miss it by mm)
    back = np.abs(signed_distance(mesh, true.sample(5000, seed=1)))
    assert np.percentile(back, 95) < 0.004, np.percentile(back, 95)


def test_carved_volume_table_rule_frees_the_never_seen_slab_under_the_table():
    """The decision rule on hand-set evidence: a 4 cm cube observed on its sides and top, and a
    slab below it with some object-surface evidence (the 15 mm slab of the demo box, which closed
    as inside) that lies under the table plane in 70 % of the key frames.
    With the table evidence the slab is outside; voxels under the table in only 5 % of the frames
    (mis-tracked ones) stay as they were."""
    from hoic.tracking.reconstruction import CarvedVolume

    vol = CarvedVolume(np.array([-0.03, -0.03, -0.03]), np.array([0.03, 0.03, 0.05]))
    P = vol.points
    inner = np.all(np.abs(P[:, :2]) < 0.02, axis=1)
    shell = inner & (P[:, 2] > 0.0) & (P[:, 2] < 0.04)
    d_side = 0.02 - np.abs(P[:, :2]).max(axis=1)
    d = np.minimum(d_side, np.minimum(P[:, 2], 0.04 - P[:, 2]))  # distance inside the cube
    band = shell & (d < 0.004)
    vol.tsdf[band] = -d[band] / vol.trunc
    vol.weight[band] = 5.0
    slab = inner & (P[:, 2] <= 0.0) & (P[:, 2] > -0.015)
    vol.hidden[slab | (shell & ~band)] = 10.0
    vol.tsdf[slab], vol.weight[slab] = -0.2, 3.0
    vol.frames = 100
    field = vol.field()
    assert np.all(field[slab] < 0)  # without table evidence: inside
    vol.below_table[slab] = 5.0  # a few mis-tracked frames only
    assert np.all(field[slab] == vol.field()[slab])
    vol.below_table[slab] = 70.0
    f2 = vol.field()
    assert np.all(f2[slab] > 0)
    assert np.all(f2[band] == field[band])  # the measured cube is untouched


def test_carved_volume_a_surface_measured_in_many_frames_outweighs_a_few_that_see_through_it():
    """The decision rule on hand-set evidence: a 4 cm cube's measured surface band (40 frames each),
    part of which a few frames (4: fingers over a mug's rim, or a mis-tracked stretch) see through.
    That part stays the measured surface; space seen through in many frames and never measured
    stays free."""
    from hoic.tracking.reconstruction import CarvedVolume

    vol = CarvedVolume(np.array([-0.03, -0.03, -0.03]), np.array([0.03, 0.03, 0.05]))
    P = vol.points
    inner = np.all(np.abs(P[:, :2]) < 0.02, axis=1) & (P[:, 2] > 0.0) & (P[:, 2] < 0.04)
    d = np.minimum(0.02 - np.abs(P[:, :2]).max(axis=1), np.minimum(P[:, 2], 0.04 - P[:, 2]))
    band = inner & (d < 0.004)
    vol.tsdf[band], vol.weight[band] = -d[band] / vol.trunc, 40.0
    vol.hidden[inner & ~band] = 10.0
    notch = band & (P[:, 0] > 0.01) & (P[:, 2] > 0.03)
    vol.seen_through[notch], vol.hidden[notch] = 4.0, 2.0
    outside = ~inner & (P[:, 2] > 0.045)
    vol.seen_through[outside] = 20.0
    vol.frames = 100
    field = vol.field()
    assert notch.sum() > 50
    assert np.all(field[notch] == vol.tsdf[notch])  # the measured surface, not carved
    assert np.all(field[outside] > 0)
    assert np.all(field[inner & ~band] < 0)


def _turn_on_table(true, height_m: float, frames: int, step_deg: float, integrate) -> None:
    """Render ``true`` turning about the vertical at ``height_m`` above the table; its object pixels
    less than 8 mm above the table count as table (segmentation's table_margin_m). Each frame goes
    to ``integrate(depth, mask, K, camera_from_object, table)`` at half resolution."""
    intr = camera()
    r = SceneRenderer(intr, true, object_rgb=BOX_RGB)
    K = intr.K.copy()
    K[:2] /= 2
    cam_from_world = np.linalg.inv(intr.world_from_camera)
    W = intr.world_from_camera
    table = np.append(W[2, :3], W[2, 3])  # world z = 0 in the camera frame
    rng = np.random.default_rng(0)
    for i in range(frames):
        T = np.eye(4)
        T[:3, :3] = geometry.rotvec_to_mat(np.array([0.0, 0.0, np.radians(step_deg * i)]))
        T[:3, 3] = [0.0, 0.0, height_m]
        f = r.render(None, geometry.mat_to_pose(T))
        d = add_sensor_noise(f.depth, rng)[::2, ::2]
        v, u = np.mgrid[: d.shape[0], : d.shape[1]]
        pts = np.stack([(u - K[0, 2]) / K[0, 0] * d, (v - K[1, 2]) / K[1, 1] * d, d], -1)
        mask = f.object[::2, ::2] & (pts @ table[:3] + table[3] > 0.008)
        integrate(d, mask, K, cam_from_world @ T, table)
    r.close()


def test_carved_volume_keeps_the_object_above_the_table():
    """A box turning on the table: its underside is never seen and, as the tracker segments, its
    lowest 8 mm count as table. With the table plane the mesh stays above the table top and ends
    within the segmentation's margin of it."""
    from hoic.tracking.reconstruction import CarvedVolume

    true = make_mesh("box", (39, 61, 106))
    vols = {k: CarvedVolume(true.bounds[0] - 0.02, true.bounds[1] + 0.02) for k in ("plain", "table")}

    def integrate(d, mask, K, cam_from_obj, table):
        vols["plain"].integrate(d, mask, K, cam_from_obj)
        vols["table"].integrate(d, mask, K, cam_from_obj, table)

    _turn_on_table(true, 0.053, 24, 15.0, integrate)
    low = {k: clean_mesh(v.mesh(), max_faces=3000, smooth_iterations=10).bounds[0, 2] + 0.053
           for k, v in vols.items()}  # lowest point in the world frame (object frame is at z = 53 mm)
    assert -0.002 < low["table"] < 0.008 and low["table"] >= low["plain"] - 1e-9, low


def test_support_planes_groups_the_resting_frames_and_skips_lifted_ones():
    """A 4 cm cube that rested on two of its faces and was lifted 5 cm in between: one plane per
    resting face, at the face, none for the lifted frames or a single stray frame."""
    from hoic.tracking.reconstruction import support_planes

    rng = np.random.default_rng(0)
    pts = trimesh.creation.box((0.04, 0.04, 0.04)).sample(3000, seed=0)

    def frames(n, normal, d):
        nn = np.array([geometry.rotvec_to_mat(rng.normal(0, np.radians(1.5), 3)) @ np.asarray(normal, float)
                       for _ in range(n)])
        return np.column_stack([nn, d + rng.normal(0, 0.0005, n)])

    planes = np.vstack([
        frames(12, (0, 0, 1), 0.02),  # resting on its -z face
        frames(10, (0, 0, 1), 0.07),  # lifted 5 cm
        frames(12, (1, 0, 0), 0.02),  # resting on its -x face
        frames(1, (0, 1, 0), 0.02),  # one stray frame
    ])
    got = support_planes(pts, planes, rest_gap_m=0.015)
    assert len(got) == 2, got
    got = got[np.argsort(-got[:, 2])]
    for pl, n in zip(got, ((0, 0, 1), (1, 0, 0)), strict=True):
        assert np.degrees(np.arccos(np.clip(pl[:3] @ n, -1, 1))) < 2.0, pl
        assert abs(pl[3] - 0.02) < 0.001, pl
    assert len(support_planes(pts, planes[12:22], rest_gap_m=0.015)) == 0  # lifted only


def test_carved_volume_support_plane_closes_a_lying_cylinder_down_to_the_table():
    """A cylinder lying on its side, turning on the table, seen from above: the camera never sees
    its lower half. The convex hull of what it saw closes it flat well above the table; extruded
    onto the plane it rested on, the carved fusion recovers the volume and the surface."""
    from hoic.tracking.reconstruction import CarvedVolume

    r_m = 0.03
    true = trimesh.creation.cylinder(radius=r_m, height=0.1, sections=64,
                                     transform=trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    lo, hi = true.bounds[0] - 0.02, true.bounds[1] + 0.02
    resting = np.array([[0.0, 0.0, 1.0, r_m]])  # the table in the object frame: z = -r
    vols = {"hull": CarvedVolume(lo, hi), "support": CarvedVolume(lo, hi, support=resting)}

    def integrate(*frame):
        for vol in vols.values():
            vol.integrate(*frame)

    _turn_on_table(true, r_m, 16, 11.25, integrate)
    meshes = {k: clean_mesh(v.mesh(), max_faces=3000, smooth_iterations=10) for k, v in vols.items()}
    ratio = {k: m.volume / true.volume for k, m in meshes.items()}
    surface = true.sample(5000, seed=1)
    back = {k: np.percentile(np.abs(signed_distance(m, surface)), 95) for k, m in meshes.items()}
    low = {k: m.bounds[0, 2] + r_m for k, m in meshes.items()}  # lowest point above the table
    assert low["hull"] > 0.003 and back["hull"] > 0.005, (ratio, back, low)  # the gap the plane closes
    assert -0.0025 < low["support"] < 0.002 and back["support"] < 0.004, (ratio, back, low)
    assert abs(ratio["support"] - 1) < 0.15, ratio  # the wedges by the table the camera never sees fill


def test_carved_volume_opens_a_cup_where_the_camera_sees_into_it():
    """A mug turning upright on the table, seen obliquely from above: the camera sees the upper
    part of the far inner wall through the opening. Object pixels see through the space in front
    of their surface, so that part of the cup's inside is free (with non-object pixels only it
    closed as inside); the walls stay inside."""
    from hoic.tracking.reconstruction import CarvedVolume

    mug, _ = shapes.mug()
    mug.apply_scale(1e-3)
    vol = CarvedVolume(mug.bounds[0] - 0.01, mug.bounds[1] + 0.01, edge_px=1)
    _turn_on_table(mug, 0.0, 12, 30.0, vol.integrate)
    field = vol.field()
    P = vol.points * 1e3
    r = np.hypot(P[:, 0], P[:, 1])
    top = (r < shapes.MUG_R - shapes.MUG_T - 3) & (np.abs(P[:, 2] - (shapes.MUG_H - 15)) < 5)
    wall = (r > shapes.MUG_R - shapes.MUG_T + 1.5) & (r < shapes.MUG_R - 1.5) & (P[:, 2] > 12)
    wall &= P[:, 2] < shapes.MUG_H - 3
    assert np.mean(field[top] > 0) > 0.7, np.mean(field[top] > 0)  # non-object pixels only: 0.25
    assert np.mean(field[wall] < 0) > 0.99, np.mean(field[wall] < 0)


def test_carved_volume_edge_pixels_are_no_evidence_of_free_space():
    """``edge_px``: a non-object pixel beside the object's mask (where a voxel at the object's edge
    lands about half the time, and where segmentation rejects mixed-colour pixels) does not carve;
    one farther out carves as before."""
    import cv2

    from hoic.camera import to_pixels
    from hoic.tracking.reconstruction import CarvedVolume

    K = np.array([[300.0, 0.0, 80.0], [0.0, 300.0, 60.0], [0.0, 0.0, 1.0]])
    depth = np.full((120, 160), 0.6)  # a wall 60 cm away; the voxels stand 30-40 cm from the camera
    mask = np.zeros(depth.shape, bool)
    mask[50:70, 70:90] = True
    cam_from_obj = np.eye(4)
    cam_from_obj[2, 3] = 0.35
    lo, hi = np.array([-0.03, -0.03, -0.03]), np.array([0.03, 0.03, 0.03])
    counts = {}
    for e in (0, 1):
        vol = CarvedVolume(lo, hi, edge_px=e)
        vol.integrate(depth, mask, K, cam_from_obj)
        counts[e] = vol.seen_through.copy()
    c = vol.points + cam_from_obj[:3, 3]
    u, v = np.round(to_pixels(c, K)).astype(int).T
    inside = (u >= 0) & (u < 160) & (v >= 0) & (v < 120)
    dist = np.full(len(c), np.inf)  # chessboard distance of each voxel's pixel to the mask
    d_img = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_C, 3)
    dist[inside] = d_img[v[inside], u[inside]]
    beside, far = dist == 1, (dist >= 2) & np.isfinite(dist)
    assert beside.sum() > 20 and np.all(counts[0][beside] == 1) and np.all(counts[1][beside] == 0)
    np.testing.assert_array_equal(counts[1][far], counts[0][far])
    assert np.all(counts[0][far] == 1)


def test_seen_through_share_tells_a_wrong_spin_that_still_fits_the_depth():
    """A mug seen at rest: at its true pose a key frame sees through almost none of the mug's
    surface; at the pose turned 60 degrees about its axis (the tracker's spin lost while the hand
    hid the handle) the body still fits the depth to the noise, but the handle stands where the
    frame saw the table. ``build_object`` leaves such key frames out of the carving
    (``object_model.keyframe_max_seen_through``); before, they cut a notch where the handle is."""
    from scipy.spatial import cKDTree

    from hoic.object.canonical import _keyframe_error
    from hoic.tracking.reconstruction import seen_through_share

    mug, _ = shapes.mug()
    mug.apply_scale(1e-3)
    intr = camera()
    r = SceneRenderer(intr, mug, object_rgb=BOX_RGB)
    K = intr.K.copy()
    K[:2] /= 2
    T = np.eye(4)
    T[:3, :3] = geometry.rotvec_to_mat(np.array([0.0, 0.0, np.radians(-60.0)]))  # handle seen from the side
    f = r.render(None, geometry.mat_to_pose(T))
    r.close()
    d = add_sensor_noise(f.depth, np.random.default_rng(0))[::2, ::2]
    mask = f.object[::2, ::2]
    cam_from_obj = np.linalg.inv(intr.world_from_camera) @ T
    spun = np.eye(4)
    spun[:3, :3] = geometry.rotvec_to_mat(np.array([0.0, 0.0, np.radians(60.0)]))
    pts = mug.sample(5000, seed=0)
    share = {k: seen_through_share(pts, d, mask, K, cam_from_obj @ S, edge_px=1)
             for k, S in (("true", np.eye(4)), ("spun", spun))}
    assert share["true"] < 0.01 and share["spun"] > 0.03, share
    # what the key frame check had before: the spun pose's object points still lie on the surface
    err = _keyframe_error((d * 1e3).astype(np.uint16), mask, K, cam_from_obj @ spun, cKDTree(pts))
    assert err < 0.004, err
