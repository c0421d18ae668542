"""Object ICP against the TSDF model recovers a known rigid motion."""

from __future__ import annotations

import numpy as np
import pytest
from clips import BOX_RGB, camera

from hoic import geometry
from hoic.synth.objects import make_mesh
from hoic.testing.render import SceneRenderer, add_sensor_noise
from hoic.tracking.object_tracker import ObjectTracker
from hoic.tracking.segmentation import backproject


@pytest.mark.parametrize("still_tol_m", [0.0, 1e-4])  # a motion the points show is taken with the rule on
def test_icp_recovers_known_rigid_motion(still_tol_m):
    intr = camera()
    r = SceneRenderer(intr, make_mesh("box", (39, 61, 106)), object_rgb=BOX_RGB)
    K = intr.K.copy()
    K[:2] /= 2
    tr = ObjectTracker(K, 320, 240, intr.world_from_camera, still_tol_m=still_tol_m)
    rng = np.random.default_rng(0)
    n = 16
    gt, est = [], []
    for i in range(n):
        s = i / (n - 1)
        # slide 3 cm, lift 2 cm, turn 25 deg about z and 10 deg about x
        R = geometry.rotvec_to_mat(np.array([0.17 * s, 0.0, 0.44 * s]))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, [0.03 * s, 0.0, 0.06 + 0.02 * s]
        f = r.render(None, geometry.mat_to_pose(T))
        d = add_sensor_noise(f.depth, rng)[::2, ::2]
        fit = tr.step(d, f.object[::2, ::2])
        assert not fit.lost, f"frame {i}: fitness {fit.fitness:.2f}"
        gt.append(T)
        est.append(fit.world_from_object)
    r.close()
    errs, angs = [], []
    for i in range(1, n):
        rel_gt = gt[i] @ np.linalg.inv(gt[0])
        rel_est = est[i] @ np.linalg.inv(est[0])
        c = gt[0][:3, 3]  # compare where the motion takes the box centre
        errs.append(
            np.linalg.norm(geometry.transform_points(rel_gt, c) - geometry.transform_points(rel_est, c))
        )
        angs.append(np.degrees(geometry.rot_angle_between(rel_gt[:3, :3], rel_est[:3, :3])))
    # sensor noise makes a real tracker jitter (about 0.5 deg here): bound each frame and the median
    assert max(errs) < 0.003 and np.median(errs) < 0.0015, np.round(np.array(errs) * 1e3, 2)
    assert max(angs) < 3.0 and np.median(angs) < 1.0, np.round(angs, 2)


def test_too_few_points_is_lost_and_holds_the_pose():
    intr = camera()
    K = intr.K.copy()
    K[:2] /= 2
    tr = ObjectTracker(K, 320, 240, intr.world_from_camera)
    fit = tr.step(np.zeros((240, 320), np.float32), np.zeros((240, 320), bool))
    assert fit.lost and not tr.started


def _pose(x, turn=0.0):
    T = np.eye(4)
    T[:3, :3] = geometry.rotvec_to_mat(np.array([0.0, 0.0, turn]))
    T[:3, 3] = [x, 0.0, 0.1]
    return T


def test_hidden_object_stays_then_moves_with_the_hand_that_hid_it():
    from hoic.tracking.object_tracker import hidden_pose

    hand0, obj0 = _pose(0.0), _pose(0.05)  # lost from view 5 cm from the palm
    # the grasp closes, the hand has not moved yet: the object stays where it was
    np.testing.assert_array_equal(hidden_pose(hand0, obj0, _pose(0.004), 0.01, 0.12), obj0)
    # lifted and turned: the object keeps its pose relative to the palm
    now = _pose(0.03, turn=0.5)
    W = hidden_pose(hand0, obj0, now, 0.01, 0.12)
    np.testing.assert_allclose(np.linalg.inv(now) @ W, np.linalg.inv(hand0) @ obj0, atol=1e-12)
    # a hand 20 cm away did not hide it in a grasp: nothing is carried
    assert hidden_pose(_pose(-0.15), obj0, _pose(0.0), 0.01, 0.12) is None


def test_a_fit_that_sinks_the_model_into_the_table_is_no_fit():
    import open3d as o3d

    intr = camera()
    r = SceneRenderer(intr, make_mesh("box", (39, 61, 106)), object_rgb=BOX_RGB)
    K = intr.K.copy()
    K[:2] /= 2
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.06]  # the box's bottom 7 mm above the table top
    f = r.render(None, geometry.mat_to_pose(T))
    r.close()
    d, m = f.depth[::2, ::2], f.object[::2, ::2]
    trackers = {lim: ObjectTracker(K, 320, 240, intr.world_from_camera, max_below_table_m=lim) for lim in (0.01, None)}
    for tr in trackers.values():
        for _ in range(4):
            assert not tr.step(d, m).lost
    for drop, ok in ((0.01, True), (0.04, False)):  # the model's lowest point 3 mm / 33 mm into the table
        W = trackers[0.01].world_from_object.copy()
        W[2, 3] -= drop
        res = o3d.pipelines.registration.RegistrationResult()
        res.fitness, res.inlier_rmse = 0.95, 0.001
        res.transformation = np.linalg.inv(W) @ intr.world_from_camera  # camera -> object, as ICP returns
        assert trackers[0.01]._ok(res) is ok
        assert trackers[None]._ok(res)  # no table: any well-matching fit


def _tracked_box(**kw):
    """A box on the table, tracked for 4 frames; (tracker, depth, mask, intrinsics)."""
    intr = camera()
    r = SceneRenderer(intr, make_mesh("box", (39, 61, 106)), object_rgb=BOX_RGB)
    K = intr.K.copy()
    K[:2] /= 2
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.06]
    f = r.render(None, geometry.mat_to_pose(T))
    r.close()
    d, m = f.depth[::2, ::2].copy(), f.object[::2, ::2].copy()
    tr = ObjectTracker(K, 320, 240, intr.world_from_camera, **kw)
    for _ in range(4):
        assert not tr.step(d, m).lost
    return tr, d, m, intr


def test_free_space_sees_a_model_where_the_camera_sees_through():
    tr, d, m, intr = _tracked_box()
    W = tr.world_from_object.copy()
    assert tr.free_space(W) < 0.05  # the tracked pose: the model is where the camera sees the box
    aside = W.copy()
    aside[0, 3] += 0.05  # 5 cm sideways: the camera sees the table where much of the model stands
    assert tr.free_space(aside) > 0.3
    away = W.copy()  # 3 cm further along the line of sight: behind the seen surface, no evidence
    ray = W[:3, 3] - intr.world_from_camera[:3, 3]
    away[:3, 3] += 0.03 * ray / np.linalg.norm(ray)
    assert tr.free_space(away) < 0.05


def _counting(fn, calls: list):
    def wrapped(*a, **k):
        calls.append(1)
        return fn(*a, **k)

    return wrapped


def test_a_fit_whose_model_stands_in_free_space_is_not_fused():
    """Only the box's upper half is segmented and the camera sees the table through its lower half
    (as where a hand's shadow or a wrong segmentation leaves a hole): the upper half still fits, but
    the model's lower half stands in free space, so with the gate the frame is tracked, not fused."""
    counts = {}
    for gate in (0.1, 1.0):
        tr, d, m, _ = _tracked_box(fuse_free_space=gate)
        rows = np.nonzero(m.any(axis=1))[0]
        lower = np.zeros_like(m)
        lower[rows[len(rows) // 2] :] = m[rows[len(rows) // 2] :]
        d[lower] = d[lower] + 0.3  # seen through: 30 cm further, the table behind
        fused = []
        tr.volume.integrate = _counting(tr.volume.integrate, fused)
        for _ in range(3):
            assert not tr.step(d, m & ~lower).lost
        counts[gate] = len(fused)
    assert counts == {0.1: 0, 1.0: 3}, counts


def test_a_fit_slid_into_the_table_is_lifted_onto_it():
    """Only the box's front face is in view (a plane: it does not fix the pose along itself), and
    the tracker's last pose has slid 4 cm down: ICP keeps the slid pose, fitting as well as the
    true one. The table test rejects it; lifted onto the table and fitted again, the frame is
    tracked within the few mm the unseen bottom leaves open."""
    tr, d, m, intr = _tracked_box(max_below_table_m=0.01)
    true = tr.world_from_object.copy()
    K = intr.K.copy()
    K[:2] /= 2
    pts = geometry.transform_points(intr.world_from_camera, backproject(d, K))
    front = m & (pts[..., 2] < pts[m][:, 2].max() - 0.005)  # the top face left out
    slid = true.copy()
    slid[2, 3] -= 0.04
    tr.world_from_object, tr._prev = slid.copy(), slid.copy()
    fit = tr.step(d, front)
    assert not fit.lost
    assert tr._lowest(fit.world_from_object) >= -0.01
    assert abs(fit.world_from_object[2, 3] - true[2, 3]) < 0.012



def _cloud(points, normals):
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pc.normals = o3d.utility.Vector3dVector(normals)
    return pc


def _side_of_a_lying_cylinder(n, x_range, rng, radius=0.03):
    """Points (n, 3) and outward normals on the curved side of a cylinder along x (no end faces)."""
    x = rng.uniform(*x_range, n)
    a = rng.uniform(0.0, np.pi, n)  # the upper half, the side a camera above sees
    normal = np.stack([np.zeros(n), np.cos(a), np.sin(a)], axis=1)
    return np.column_stack([x, np.zeros(n), np.zeros(n)]) + radius * normal, normal


def test_a_fit_free_to_slide_along_the_cylinder_axis_keeps_the_last_position_there():
    import open3d as o3d

    rng = np.random.default_rng(0)
    pts, normals = _side_of_a_lying_cylinder(3000, (-0.05, 0.05), rng)
    seen, _ = _side_of_a_lying_cylinder(400, (-0.02, 0.02), rng)  # the hand covers both ends
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(seen))
    start = np.eye(4)
    start[:3, 3] = [0.015, 0.0, 0.002]  # slid 15 mm along the axis and 2 mm up since the last frame
    shifts = {}
    for ratio in (0.0, 0.05):
        tr = ObjectTracker(np.eye(3), 1, 1, np.eye(4), degenerate_ratio=ratio)  # camera frame = world
        tr.use_model(_cloud(pts, normals))
        tr.world_from_object = np.eye(4)  # the last pose: the true one
        res = tr._icp(src, start, tr.max_dist)
        T = tr._pose(res)
        assert abs(T[2, 3]) < 5e-4, T[:3, 3]  # the visible side fixes the height either way
        if ratio > 0:
            T = tr.hold_degenerate(seen, res, T)
            assert abs(T[2, 3]) < 5e-4 and abs(T[1, 3]) < 5e-4, T[:3, 3]
        shifts[ratio] = T[0, 3]
    assert shifts[0.0] > 0.01  # plain ICP stays wherever it starts along the axis
    assert abs(shifts[0.05]) < 1e-3, shifts  # the degenerate direction keeps the last pose
    # ... or the pose it is told to keep there (the last one moved with the hand that holds it)
    carried = np.eye(4)
    carried[:3, 3] = [0.008, 0.004, 0.0]
    T = tr.hold_degenerate(seen, res, tr._pose(res), carried)
    np.testing.assert_allclose(T[:3, 3], [0.008, 0.0, 0.0], atol=5e-4)  # across the axis: the fit


def test_a_fit_of_a_box_corner_keeps_every_direction():
    import open3d as o3d

    rng = np.random.default_rng(1)
    mesh = make_mesh("box", (39, 61, 106))
    pts, faces = mesh.sample(4000, return_index=True)
    normals = mesh.face_normals[faces]
    pts, normals = np.asarray(pts), np.asarray(normals)
    view = np.array([1.0, 1.0, 1.0])  # three faces in view
    front = normals @ view > 0
    seen = pts[front][rng.choice(front.sum(), 500, replace=False)]
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(seen))
    tr = ObjectTracker(np.eye(3), 1, 1, np.eye(4), degenerate_ratio=0.05)
    tr.use_model(_cloud(pts, normals))
    last = np.eye(4)
    last[:3, 3] = [0.004, -0.003, 0.002]  # the box moved 5.4 mm since the last frame
    tr.world_from_object = last
    res = tr._icp(src, last, tr.max_dist)
    T = tr.hold_degenerate(seen, res, tr._pose(res))
    np.testing.assert_allclose(T[:3, 3], 0.0, atol=5e-4)  # all of the move is kept


def _slid_cylinder_fit(moved):
    """A tracker whose last pose is the identity and an ICP fit of the side of a lying cylinder
    (ends hidden) that is at ``moved`` (world_from_object), started 15 mm along the axis from it."""
    import open3d as o3d

    rng = np.random.default_rng(2)
    pts, normals = _side_of_a_lying_cylinder(3000, (-0.05, 0.05), rng)
    seen, _ = _side_of_a_lying_cylinder(400, (-0.02, 0.02), rng)
    seen = seen @ moved[:3, :3].T + moved[:3, 3] + rng.normal(0.0, 3e-4, seen.shape)
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(seen))
    tr = ObjectTracker(np.eye(3), 1, 1, np.eye(4), still_tol_m=1e-4)  # camera frame = world
    tr.use_model(_cloud(pts, normals))
    tr.world_from_object = np.eye(4)
    start = moved.copy()
    start[0, 3] += 0.015
    res = tr._icp(src, start, tr.max_dist)
    return tr, src, res


def test_a_fit_that_slid_where_the_points_do_not_ask_for_it_keeps_the_last_pose():
    tr, src, res = _slid_cylinder_fit(np.eye(4))
    fit = tr._pose(res)
    assert fit[0, 3] > 0.01  # ICP stays where it started along the axis
    np.testing.assert_allclose(tr.explained_pose(src, res, fit, None), np.eye(4))


def test_a_move_the_points_ask_for_is_taken_or_explained_by_the_hand():
    moved = np.eye(4)
    moved[:3, 3] = [0.0, 0.006, 0.004]  # across the axis: the visible side shows it
    tr, src, res = _slid_cylinder_fit(moved)
    fit = tr._pose(res)
    np.testing.assert_allclose(fit[1:3, 3], moved[1:3, 3], atol=5e-4)
    assert fit[0, 3] > 0.01
    # the last pose does not explain it
    np.testing.assert_allclose(tr.explained_pose(src, res, fit, None), fit)
    # the hand's motion does, and keeps the axis where the hand took it
    np.testing.assert_allclose(tr.explained_pose(src, res, fit, moved), moved)
    wrong = moved.copy()
    wrong[1, 3] -= 0.006
    # a hand that moved elsewhere does not
    np.testing.assert_allclose(tr.explained_pose(src, res, fit, wrong), fit)


def test_a_fit_that_failed_to_follow_is_not_compared_with_the_last_pose():
    # a third of the points far off the model (a fast turn ICP did not follow): the fit is poor,
    # the last pose explains the points as badly, and keeping it would lose the turn
    import open3d as o3d

    tr, src, _ = _slid_cylinder_fit(np.eye(4))
    seen = np.asarray(src.points)
    far = seen[: len(seen) // 2] + [0.0, 0.0, 0.05]
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.concatenate([seen, far])))
    start = np.eye(4)
    start[0, 3] = 0.015
    res = tr._icp(src, start, tr.max_dist)
    assert res.fitness < tr.fuse_fitness
    fit = tr._pose(res)
    assert fit[0, 3] > 0.01
    np.testing.assert_allclose(tr.explained_pose(src, res, fit, None), fit)


def _side_of_an_upright_cylinder(n, angles, rng, axis=(0.02, 0.0), radius=0.04, height=(-0.04, 0.04)):
    """Points (n, 3) and outward normals on the curved side of a cylinder along z through ``axis``."""
    a = rng.uniform(*angles, n)
    normal = np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)
    base = np.column_stack([np.full(n, axis[0]), np.full(n, axis[1]), rng.uniform(*height, n)])
    return base + radius * normal, normal


def _spin_about(axis_xy, angle):
    """world_from_object of a turn by ``angle`` about the vertical axis through ``axis_xy``."""
    c = np.array([axis_xy[0], axis_xy[1], 0.0])
    T = np.eye(4)
    T[:3, :3] = geometry.rotvec_to_mat(np.array([0.0, 0.0, angle]))
    T[:3, 3] = c - T[:3, :3] @ c
    return T


def test_a_turn_the_fit_does_not_constrain_follows_the_grip_about_the_objects_axis():
    """A mug's body while the fingers hide its handle: ICP does not fix its spin, and stays wherever
    it starts; with ``grip_ratio`` that spin is the grip's (the last pose that fixed it, moved with
    the palm), turned about the body's axis (off the object frame's origin), not about the origin."""
    import open3d as o3d

    rng = np.random.default_rng(0)
    axis = (0.02, 0.0)
    pts, normals = _side_of_an_upright_cylinder(4000, (0.0, 2 * np.pi), rng, axis)
    seen, _ = _side_of_an_upright_cylinder(400, (-2.0, -1.0), rng, axis, height=(-0.03, 0.03))
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(seen))
    start = _spin_about(axis, np.radians(30.0))  # ICP starts spun 30 degrees about the body's axis
    for ratio in (0.0, 0.01):
        tr = ObjectTracker(np.eye(3), 1, 1, np.eye(4), grip_ratio=ratio)  # camera frame = world
        tr.use_model(_cloud(pts, normals))
        tr.world_from_object = np.eye(4)
        res = tr._icp(src, start, tr.max_dist)
        fit = tr._pose(res)
        spin = np.degrees(geometry.mat_to_rotvec(fit[:3, :3])[2])
        assert spin > 20.0, spin  # plain ICP keeps the spin it started with: nothing in view fixes it
        if ratio == 0.0:
            continue
        grip = _spin_about(axis, np.radians(5.0))  # the palm turned the held object by 5 degrees
        T = tr.follow_grip(seen, res, fit, grip)
        # the spin (and the patch's weak turn about its normal)
        assert tr.weak_rotations >= 1 and tr.grip_followed
        np.testing.assert_allclose(np.degrees(geometry.mat_to_rotvec(T[:3, :3])), [0.0, 0.0, 5.0], atol=1.0)
        # turned about the body's axis: the axis stays where the fit put it (about the origin it
        # would have moved 10 mm)
        c = np.array([axis[0], axis[1], 0.0])
        np.testing.assert_allclose(
            geometry.transform_points(T, c[None])[0], geometry.transform_points(fit, c[None])[0], atol=1e-3
        )
        # no palm holds it: the fit as it is
        np.testing.assert_allclose(tr.follow_grip(seen, res, fit, None), fit)
        assert not tr.grip_followed
        # a grip far from where the fit puts the object (a palm passing by) is not followed
        away = grip.copy()
        away[:3, 3] += [0.0, 0.05, 0.0]
        np.testing.assert_allclose(tr.follow_grip(seen, res, fit, away), fit)
        assert not tr.grip_followed


def test_a_fit_that_fixes_every_rotation_ignores_the_grip():
    import open3d as o3d

    rng = np.random.default_rng(1)
    faces = []
    for k in range(3):  # three faces of a box corner: every rotation is fixed
        p = rng.uniform(0.0, 0.04, (600, 3))
        p[:, k] = 0.0
        n = np.zeros((600, 3))
        n[:, k] = -1.0
        faces.append((p, n))
    pts = np.concatenate([f[0] for f in faces])
    normals = np.concatenate([f[1] for f in faces])
    tr = ObjectTracker(np.eye(3), 1, 1, np.eye(4), grip_ratio=0.01)
    tr.use_model(_cloud(pts, normals))
    tr.world_from_object = np.eye(4)
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[::4]))
    res = tr._icp(src, np.eye(4), tr.max_dist)
    fit = tr._pose(res)
    grip = _spin_about((0.0, 0.0), np.radians(5.0))
    np.testing.assert_allclose(tr.follow_grip(pts[::4], res, fit, grip), fit)
    assert tr.weak_rotations == 0 and not tr.grip_followed
