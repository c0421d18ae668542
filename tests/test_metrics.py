"""Metrics (Sec. 4.2) on hand-made trajectories with known answers: pure functions and the
evaluation stage (``hoic.eval.evaluate``) with the real collision models, contact QP and renderer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from builders import eval_intrinsics, write_eval_capture, write_eval_object

from hoic import geometry, hand
from hoic.capture import Capture, CaptureError
from hoic.eval import metrics
from hoic.eval.evaluate import evaluate_trajectory, load_trajectory

FPS = 30.0
FAR_HAND = np.r_[0.0, 0.0, -5.0, np.zeros(23)]  # hand far below the scene: no contact, no occlusion


def _traj(T: int, obj_pos: np.ndarray, hand_pose: np.ndarray = FAR_HAND, quat=(1.0, 0, 0, 0)) -> dict:
    obj_pos = np.broadcast_to(np.asarray(obj_pos, float), (T, 3))
    quat = np.broadcast_to(np.asarray(quat, float), (T, 4))
    return {"hand_pose": np.tile(hand_pose, (T, 1)), "object_pose": np.concatenate([obj_pos, quat], axis=1)}


def _evaluate(tmp_path, traj, labels=None, masks=None, **kw):
    obj = write_eval_object(tmp_path / "object")
    cap = write_eval_capture(tmp_path / "cap", len(traj["hand_pose"]), labels, masks)
    capture = Capture.open(cap)
    kw.setdefault("table_height", 0.0)
    return evaluate_trajectory(
        traj, capture, obj, method="test", world_from_camera=capture.intrinsics.world_from_camera, **kw
    )


# ------------------------------------------------------------------------------- pure functions


def test_constant_acceleration_is_recovered():
    t = np.arange(20) / FPS
    a = np.array([0.3, -1.2, 2.0])
    x = np.array([0.1, 0.2, 0.3]) + np.outer(t, [0.5, 0.0, -0.2]) + 0.5 * np.outer(t * t, a)
    acc = metrics.acceleration(x, FPS)
    assert np.isnan(acc[0]).all() and np.isnan(acc[-1]).all()
    np.testing.assert_allclose(acc[1:-1], np.tile(a, (18, 1)), atol=1e-9)
    assert metrics.smoothness(x[:, None, :], FPS) == pytest.approx(100.0 * np.linalg.norm(a))
    np.testing.assert_allclose(metrics.frame_velocity(x, FPS)[5], [0.5, 0.0, -0.2] + a * t[5], atol=1e-9)


def test_constant_angular_acceleration_about_a_fixed_axis():
    t = np.arange(12) / FPS
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    w0, alpha = 0.7, 3.0
    angle = w0 * t + 0.5 * alpha * t * t
    q = geometry.rotvec_to_quat(angle[:, None] * axis)
    w, wdot = metrics.angular_motion(q, FPS)
    np.testing.assert_allclose(wdot[1:-1], np.tile(alpha * axis, (10, 1)), atol=1e-6)
    np.testing.assert_allclose(w[4], (w0 + alpha * t[4]) * axis, atol=1e-6)


def test_known_projection_gives_known_ape():
    intr = eval_intrinsics()
    T = intr.world_from_camera
    p_cam = np.array([[0.1, 0.05, 0.5], [-0.02, 0.03, 0.4]])
    world = p_cam @ T[:3, :3].T + T[:3, 3]
    px = metrics.project_points(world, intr.K, T)
    np.testing.assert_allclose(px[0], [intr.fx * 0.2 + intr.cx, intr.fy * 0.1 + intr.cy])
    labels = px + np.array([3.0, 4.0])  # 5 px off everywhere
    labels[1] = np.nan  # unlabelled: skipped
    assert metrics.average_pixel_error(px, labels) == pytest.approx(5.0)
    assert np.isnan(metrics.project_points([[0, 0, 1.0]], intr.K, T)).all()  # behind the camera


def test_mask_iou_and_penetration_aggregation():
    a = np.zeros((10, 10), bool)
    b = np.zeros((10, 10), bool)
    a[:, :6] = True
    b[:, 3:] = True
    assert metrics.mask_iou(a, b) == pytest.approx(30 / 100)
    assert np.isnan(metrics.mask_iou(np.zeros((3, 3), bool), np.zeros((3, 3), bool)))
    per = metrics.penetration_per_frame(np.array([0.001, 0.003, -0.002, 0.0005]), np.array([0, 0, 2, 3]), 5)
    np.testing.assert_allclose(per, [0.003, np.nan, 0.0, 0.0005, np.nan])
    assert metrics.mean_penetration(per) == pytest.approx((0.003 + 0.0 + 0.0005) / 3)


def test_object_pose_errors_through_the_alignment():
    # the reconstructed frame is the true one shifted by 1 cm and turned 90 deg about z
    obj_from_true = geometry.pose_to_mat(np.r_[0.01, 0, 0, geometry.rotvec_to_quat([0, 0, np.pi / 2])])
    gt = np.array([[0.1, 0.2, 0.3, 1, 0, 0, 0]])
    est_exact = geometry.mat_to_pose(geometry.pose_to_mat(gt) @ np.linalg.inv(obj_from_true))
    pos, rot = metrics.object_pose_errors(est_exact, gt, obj_from_true, np.zeros(3))
    assert pos[0] == pytest.approx(0.0, abs=1e-9) and rot[0] == pytest.approx(0.0, abs=1e-6)
    est = est_exact.copy()
    est[:, 2] += 0.004
    pos, _ = metrics.object_pose_errors(est, gt, obj_from_true, np.zeros(3))
    assert pos[0] == pytest.approx(4.0)


def test_relative_motion_error_needs_no_alignment():
    from hoic.eval.tracking import relative_motion_error

    rng = np.random.default_rng(0)
    true = geometry.pose_to_mat(np.c_[rng.normal(0, 0.1, (6, 3)), rng.normal(size=(6, 4))])
    X = geometry.pose_to_mat(np.r_[0.03, -0.01, 0.02, geometry.rotvec_to_quat([0.3, -1.0, 2.0])])
    track = true @ X  # the tracker's own object frame: right motion, arbitrary frame
    track[0] = np.nan  # no fit at the first frame: the motion is measured from the second on
    c = np.array([0.01, 0.02, -0.03])  # a point of the true object
    err = relative_motion_error(track, true, c)
    assert np.isnan(err[0]) and np.allclose(err[1:], 0.0, atol=1e-12)
    track[4, :3, 3] += [0.0, 0.005, 0.0]  # a frame 5 mm off (its translation: any point moves 5 mm)
    err = relative_motion_error(track, true, c)
    assert err[4] == pytest.approx(0.005) and np.allclose(np.delete(err[1:], 3), 0.0, atol=1e-12)


# --------------------------------------------------------------- stage: contacts, QP, renders


def test_constant_acceleration_object_gives_that_smoothness(tmp_path):
    T = 10
    t = np.arange(T) / FPS
    a = np.array([0.0, 0.5, 1.5])  # m/s^2
    pos = np.array([0.0, 0.0, 0.3]) + 0.5 * np.outer(t * t, a)
    ev = _evaluate(tmp_path, _traj(T, pos))
    assert ev.row["obj_smo"] == pytest.approx(100.0 * np.linalg.norm(a), rel=1e-9)
    assert ev.row["hand_smo"] == pytest.approx(0.0, abs=1e-9)  # the hand stands still


def test_mesh_pushed_2mm_in_gives_2mm_penetration(tmp_path):
    # flat hand, palm down at the origin: the index/middle/ring proximal capsules (radius 10 mm)
    # hang lowest; a box top 2 mm above their bottom, well inside the box's top face
    kin = hand.HandKinematics()
    pose = np.zeros(26)
    a, b, r = kin.capsules_world(kin.forward(pose))
    bottom = -0.010
    box_top = bottom + 0.002
    centre = np.array([-0.01, 0.085, box_top - 0.02])  # under the fingers, clear of the palm and thumb
    reach = (np.maximum(a[:, 1], b[:, 1]) > centre[1] - 0.03) & (np.minimum(a[:, 2], b[:, 2]) - r < box_top)
    assert reach.any()
    ev = _evaluate(tmp_path, _traj(3, centre, hand_pose=pose), table_height=None)
    assert ev.row["pen_mm"] == pytest.approx(2.0, abs=0.02)
    np.testing.assert_allclose(ev.series["pen_mm"], 2.0, atol=0.02)
    # 2.2 mm lower: the visual surface 0.2 mm below the hand, the collision part (1.5 mm inside)
    # 1.7 mm: a contact within the 2 mm margin, but no penetration
    ev = _evaluate(tmp_path / "apart", _traj(3, centre - [0, 0, 0.0022], hand_pose=pose), table_height=None)
    assert ev.series["hand_contacts"].min() > 0
    assert ev.row["pen_mm"] == pytest.approx(0.0, abs=1e-6)


def _palm_up_hold(T: int) -> dict:
    """An open hand palm up (rotated pi about y) at 20 cm, a box lying across the flat fingers
    (clear of the palm and thumb), 1 mm into the proximal phalanges (radius 10 mm): the collision
    part is then 0.5 mm above them, a contact within the margin, as a resting hold looks."""
    pose = np.zeros(26)
    pose[:3] = [0.0, 0.0, 0.2]
    pose[3:6] = [0.0, np.pi, 0.0]
    finger_top = 0.2 + 0.010
    box = np.array([0.0, 0.08, finger_top + 0.02 - 0.001])
    return _traj(T, box, hand_pose=pose)


def test_static_grasp_is_plausible(tmp_path):
    ev = _evaluate(tmp_path, _palm_up_hold(6), table_height=None)
    assert ev.series["hand_contacts"][1:-1].min() > 0
    assert ev.row["phys_pct"] == pytest.approx(100.0)
    assert np.nanmax(ev.series["residual_ratio"]) < 1e-6


def test_object_resting_on_the_table_is_plausible_and_floating_is_not(tmp_path):
    on_table = _evaluate(tmp_path / "rest", _traj(6, [0.0, 0.0, 0.02 - 0.001]))
    assert on_table.series["support_contacts"].min() > 0
    assert on_table.row["phys_pct"] == pytest.approx(100.0)
    floating = _evaluate(tmp_path / "float", _traj(6, [0.0, 0.0, 0.15]))
    assert floating.row["phys_pct"] == pytest.approx(0.0)
    assert np.nanmin(floating.series["residual_ratio"]) == pytest.approx(9.81, rel=1e-6)  # all of g
    # the paper's hand-contacts-only variant: the table does not hold the box up
    hand_only = _evaluate(tmp_path / "hand_only", _traj(6, [0.0, 0.0, 0.02 - 0.001]), support_contacts=False)
    assert hand_only.row["phys_pct"] == pytest.approx(0.0)


def test_free_fall_without_contact_is_implausible(tmp_path):
    # a ballistic box has zero residual (a = g) but moves without contact: implausible (Sec. 4.2)
    T = 8
    t = np.arange(T) / FPS
    pos = np.array([0.0, 0.0, 0.3]) + np.outer(t, [0.2, 0, 0]) + 0.5 * np.outer(t * t, [0, 0, -9.81])
    ev = _evaluate(tmp_path, _traj(T, pos))
    assert np.nanmax(ev.series["residual_ratio"]) < 1e-6
    assert ev.row["phys_pct"] == pytest.approx(0.0)


def _box_top_rect(intr, centre, extents) -> np.ndarray:
    """Analytic mask of the box's top face seen straight down (pixel centres inside the projection)."""
    hx, hy, hz = np.asarray(extents) / 2
    corners = np.array(
        [[centre[0] + sx * hx, centre[1] + sy * hy, centre[2] + hz] for sx in (-1, 1) for sy in (-1, 1)]
    )
    uv = metrics.project_points(corners, intr.K, intr.world_from_camera)
    (u0, v0), (u1, v1) = uv.min(0), uv.max(0)
    uu, vv = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    return (uu >= u0) & (uu <= u1) & (vv >= v0) & (vv <= v1)


def test_iou_of_a_known_render_and_hand_occlusion(tmp_path):
    from builders import EVAL_BOX_EXTENTS

    intr = eval_intrinsics()
    centre = np.array([0.0, 0.0, 0.02])
    label = _box_top_rect(intr, centre, EVAL_BOX_EXTENTS)
    # frame 0 at the labelled pose, frame 1 shifted 1 cm in x: IoU = (w - d) / (w + d) for the face
    traj = _traj(2, centre)
    traj["object_pose"][1, 0] += 0.01
    ev = _evaluate(tmp_path / "shift", traj, masks=[label, label])
    assert ev.series["obj_iou"][0] == pytest.approx(1.0, abs=0.02)
    assert ev.series["obj_iou"][1] == pytest.approx((0.06 - 0.01) / (0.06 + 0.01), abs=0.03)
    assert ev.row["obj_iou"] == pytest.approx(50.0 * (ev.series["obj_iou"][0] + ev.series["obj_iou"][1]))
    # a hand between camera and box hides part of it: the rendered (occluded) mask shrinks
    pose = np.zeros(26)
    pose[:3] = [0.0, -0.08, 0.1]
    ev = _evaluate(tmp_path / "occluded", _traj(1, centre, hand_pose=pose), masks=[label])
    assert ev.series["obj_iou"][0] < 0.9


def test_ape_and_fingertip_error_with_labels(tmp_path):
    intr = eval_intrinsics()
    pose = np.zeros(26)
    pose[:3] = [0.0, -0.05, 0.15]
    tips = hand.HandKinematics().forward(pose).tip_pos
    px = metrics.project_points(tips, intr.K, intr.world_from_camera)
    labels = {
        "fingertips_px": np.stack([px + [6.0, 8.0], px]),  # frame 0: 10 px off, frame 1: exact
        "fingertips_3d": np.stack([tips + [0.003, 0, 0], tips]),
    }
    labels["fingertips_px"][1, 2] = np.nan
    ev = _evaluate(tmp_path, _traj(2, [0.0, 0.0, 0.02 - 0.001], hand_pose=pose), labels=labels)
    np.testing.assert_allclose(ev.series["ape_px"], [10.0, 0.0], atol=1e-9)
    assert ev.row["ape_px"] == pytest.approx(50.0 / 9.0)  # 5 x 10 px + 4 x 0 px over 9 labels
    assert ev.row["fingertip_err_mm"] == pytest.approx(1.5)
    assert np.isnan(ev.row["obj_pos_err_mm"])  # no ground-truth object pose / alignment


def test_bad_trajectory_names_the_file(tmp_path):
    f = tmp_path / "bad.npz"
    np.savez(f, hand_pose=np.zeros((4, 20)), object_pose=np.zeros((4, 7)))
    with pytest.raises(CaptureError, match="bad.npz.*hand_pose.*shape"):
        load_trajectory(f)
    hp = np.zeros((4, 26))
    hp[2, 5] = np.nan
    np.savez(f, hand_pose=hp, object_pose=np.tile([0, 0, 0, 1.0, 0, 0, 0], (4, 1)))
    with pytest.raises(CaptureError, match="bad.npz.*frame 2"):
        load_trajectory(f)
    with pytest.raises(CaptureError, match="bad.npz.*4 frames.*10"):
        np.savez(f, hand_pose=np.zeros((4, 26)), object_pose=np.tile([0, 0, 0, 1.0, 0, 0, 0], (4, 1)))
        load_trajectory(f, n_frames=10)
    q = np.tile([0, 0, 0, 1.0, 0, 0, 0], (4, 1))
    q[3, 3:] = 0.0
    np.savez(f, hand_pose=np.zeros((4, 26)), object_pose=q)
    with pytest.raises(CaptureError, match="bad.npz: frame 3: 'object_pose' quaternion is zero"):
        load_trajectory(f)


def test_weight_ratio_of_a_force():
    f = np.array([[0.0, 0.0, 0.1962], [0.0, 0.0, 0.0], [0.3, 0.4, 0.0], [np.nan, 0, 0]])
    r = metrics.weight_ratio(f, 0.02, [0, 0, -9.81])
    np.testing.assert_allclose(r, [1.0, 0.0, 0.5 / 0.1962, np.nan])
    assert np.isnan(metrics.weight_ratio(f, 0.02, np.zeros(3))).all()  # no weight to compare with


def _save_trajectory(path, T, **extra):
    traj = _traj(T, [0.0, 0.0, 0.02 - 0.001])  # the box resting on the table
    np.savez(path, **traj, **extra)
    return path


def test_refined_resets_and_virtual_force_in_the_row(tmp_path):
    T = 5
    resets = np.array([False, False, True, False, True])
    force = np.array([[0, 0, 0.1], [0.02, 0, 0.05], [0, 0, 0], [0, -0.3, 0], [0.01, 0.01, 0.01]])
    f = _save_trajectory(
        tmp_path / "refined.npz", T, resets=resets, num_resets=np.int64(2), compensation_force=force
    )
    ev = _evaluate(tmp_path, load_trajectory(f, n_frames=T))
    weight = 0.02 * 9.81  # the eval box's mass, MuJoCo's default gravity
    ratio = np.linalg.norm(force, axis=1) / weight
    assert ev.row["resets"] == 2.0
    assert ev.row["comp_pct"] == pytest.approx(100.0 * ratio.mean())
    np.testing.assert_allclose(ev.series["comp_ratio"], ratio)
    np.testing.assert_array_equal(ev.series["resets"], resets.astype(float))
    # without num_resets the count is the sum of the per-frame flags
    f = _save_trajectory(tmp_path / "flags.npz", T, resets=resets.astype(np.uint8))
    ev = _evaluate(tmp_path / "flags", load_trajectory(f))
    assert ev.row["resets"] == 2.0 and np.isnan(ev.row["comp_pct"])


def test_kinematic_trajectory_has_no_resets_or_virtual_force(tmp_path):
    f = _save_trajectory(tmp_path / "kinematic.npz", 4, world_from_camera=np.eye(4))
    ev = _evaluate(tmp_path, load_trajectory(f))
    assert np.isnan(ev.row["resets"]) and np.isnan(ev.row["comp_pct"])
    assert np.isnan(ev.series["resets"]).all() and np.isnan(ev.series["comp_ratio"]).all()


def test_bad_optional_arrays_name_the_file(tmp_path):
    f = tmp_path / "refined.npz"
    for extra, match in (
        ({"resets": np.zeros((4, 1), bool)}, r"refined\.npz.*'resets'.*\(4, 1\).*\(4,\)"),
        ({"resets": np.zeros(3, bool)}, r"refined\.npz.*'resets'.*\(3,\).*\(4,\)"),
        ({"resets": np.array([0, 2, 0, 0])}, r"refined\.npz.*'resets'.*boolean"),
        ({"compensation_force": np.zeros((4, 2))}, r"refined\.npz.*'compensation_force'.*\(4, 3\)"),
        ({"num_resets": np.array([1, 2])}, r"refined\.npz.*'num_resets'"),
    ):
        _save_trajectory(f, 4, **extra)
        with pytest.raises(CaptureError, match=match):
            load_trajectory(f)


def test_labels_of_the_wrong_length_name_the_file(tmp_path):
    labels = {"fingertips_px": np.zeros((3, 5, 2))}  # the capture has 4 frames
    with pytest.raises(CaptureError, match="labels.npz.*fingertips_px.*4 frames"):
        _evaluate(tmp_path, _traj(4, [0.0, 0.0, 0.3]), labels=labels)


def test_symmetric_object_rotation_error_is_the_closest_symmetry():
    # a plain box (D2: identity + three half turns) and a body of revolution (turns about its axis)
    import trimesh

    from hoic.object.symmetry import shape_symmetries

    box = trimesh.creation.box(extents=(0.039, 0.061, 0.106))
    sym = shape_symmetries(box)
    assert len(sym) == 4
    np.testing.assert_allclose(sym[0], np.eye(4))
    cyl = trimesh.creation.cylinder(radius=0.025, height=0.12, sections=72)
    assert len(shape_symmetries(cyl)) >= 2 * 72  # every 5 deg about the axis, each also flipped
    lump = trimesh.convex.convex_hull(np.random.default_rng(0).normal(size=(40, 3)) * [0.02, 0.03, 0.05])
    assert len(shape_symmetries(lump)) == 1

    # the estimate is the truth turned 180 deg about the box's long axis (indistinguishable) plus 3 deg about x
    gt = np.array([[0.1, 0.2, 0.3, 1, 0, 0, 0]])
    half = geometry.pose_to_mat(np.r_[0, 0, 0, geometry.rotvec_to_quat([0, 0, np.pi])])
    tilt = geometry.pose_to_mat(np.r_[0, 0, 0, geometry.rotvec_to_quat([np.radians(3), 0, 0])])
    est = geometry.mat_to_pose(geometry.pose_to_mat(gt) @ half @ tilt)
    _, rot_plain = metrics.object_pose_errors(est, gt, np.eye(4), np.zeros(3))
    _, rot_sym = metrics.object_pose_errors(est, gt, sym, np.zeros(3))
    assert rot_plain[0] > 170
    assert rot_sym[0] == pytest.approx(3.0, abs=1e-6)


def test_sphere_is_symmetric_under_every_rotation():
    # a sphere's rotation is undefined: no rotation is an error, the position is its centre's
    import trimesh

    from hoic.object.symmetry import symmetry_group

    sym, any_rotation = symmetry_group(trimesh.creation.icosphere(subdivisions=3, radius=0.035))
    assert any_rotation and len(sym) == 1
    cyl = trimesh.creation.cylinder(radius=0.025, height=0.12, sections=72)
    assert not symmetry_group(cyl, n=1500)[1]  # one axis of revolution is not every rotation
    gt = np.array([[0.1, 0.2, 0.3, 1, 0, 0, 0]])
    turn = geometry.rotvec_to_quat([0.4, -1.1, 2.0])
    est = np.r_[0.1, 0.2, 0.303, turn][None]
    pos, rot = metrics.object_pose_errors(est, gt, sym, np.zeros(3), any_rotation=True)
    assert rot[0] == 0.0 and pos[0] == pytest.approx(3.0, abs=1e-6)
    _, rot_plain = metrics.object_pose_errors(est, gt, sym, np.zeros(3))
    assert rot_plain[0] > 90


def test_symmetry_search_survives_a_tolerance_where_every_axis_is_one_of_revolution():
    # a poor reconstruction's Chamfer distance (a lying cylinder's 15 mm) makes every axis one of
    # revolution; the shape is no sphere, and the grid's rotations at that tolerance stand in (the
    # symmetry search used to fail on it: no axis left to test a minimum along)
    import trimesh

    from hoic.object.symmetry import symmetry_group

    cyl = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=32)
    sym, any_rotation = symmetry_group(cyl, tol_mm=40.0, step_deg=45.0, n=300, any_rotation=False)
    assert not any_rotation and np.allclose(sym[0], np.eye(4)) and len(sym) > 2


def _scan_like(mesh, rng, noise_mm=0.5, bump_mm=1.5):
    """A scan of ``mesh``: finely tessellated, a low-frequency bump that breaks its exact symmetry,
    millimetre noise along the normals, the bottom left open (as a turntable scan)."""
    import trimesh

    m = mesh.copy()
    for _ in range(3):
        m = m.subdivide()
    v, nrm = m.vertices.copy(), m.vertex_normals
    bump = bump_mm * 1e-3 * np.sin(37 * v[:, 0] + 11) * np.cos(23 * v[:, 1])
    v += nrm * (bump + rng.normal(0.0, noise_mm * 1e-3, len(v)))[:, None]
    m = trimesh.Trimesh(v, m.faces, process=False)
    m.update_faces(m.triangles_center[:, 2] > v[:, 2].min() + 1e-3)
    m.remove_unreferenced_vertices()
    return m


def _angles_deg(sym):
    tr = np.trace(sym[:, :3, :3], axis1=1, axis2=2)
    return np.degrees(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0)))


def test_symmetries_of_scans_are_decided_at_the_mesh_accuracy():
    """A scan-like box is not exactly symmetric: at 0.5 mm only one of its half turns passes (the
    others swap the open bottom or the bump), at its accuracy (1 mm) all three do, and a small
    real turn never does; a scan-like cylinder keeps its axis of revolution but not a tilt."""
    import trimesh

    from hoic.object.symmetry import shape_symmetries

    rng = np.random.default_rng(0)
    box = _scan_like(trimesh.creation.box(extents=(0.039, 0.061, 0.106)), rng)
    assert not box.is_watertight
    tight = shape_symmetries(box, tol_mm=0.5, n=1500)
    loose = shape_symmetries(box, tol_mm=1.0, n=1500)
    assert len(tight) == 2 and len(loose) == 4
    np.testing.assert_allclose(_angles_deg(loose)[1:], 180.0, atol=1e-6)  # half turns, no turn beside one
    assert len(shape_symmetries(box, tol_mm=2.0, n=1500)) == 4  # a looser tolerance adds no slope
    # the estimate: the truth turned by a half turn only the looser tolerance accepts (one that
    # swaps the open bottom) plus 3 deg about x: a 3 deg error, not a 177 deg one
    extra = [S for S in loose if not any(np.allclose(S, T, atol=1e-6) for T in tight)]
    gt = np.array([[0.1, 0.2, 0.3, 1, 0, 0, 0]])
    tilt = geometry.pose_to_mat(np.r_[0, 0, 0, geometry.rotvec_to_quat([np.radians(3), 0, 0])])
    est = geometry.mat_to_pose(geometry.pose_to_mat(gt) @ extra[0] @ tilt)
    _, rot_tight = metrics.object_pose_errors(est, gt, tight, np.zeros(3))
    _, rot_loose = metrics.object_pose_errors(est, gt, loose, np.zeros(3))
    assert rot_tight[0] > 170
    assert rot_loose[0] == pytest.approx(3.0, abs=0.5)

    cyl = _scan_like(trimesh.creation.cylinder(radius=0.033, height=0.13, sections=64), rng)
    sym = shape_symmetries(cyl, tol_mm=1.0, n=1500)
    assert len(sym) >= 72  # every 5 deg about the axis (and flipped, the open bottom within 1 mm or not)
    # every symmetry keeps the axis on itself (up to its sign): no tilt of the axis passes
    axis = np.array([0.0, 0.0, 1.0])  # trimesh's cylinder stands on z
    moved = np.abs(np.einsum("kij,j->ki", sym[:, :3, :3], axis) @ axis)
    np.testing.assert_allclose(moved, 1.0, atol=1e-6)


def test_alignment_to_the_true_mesh_is_the_closest_not_the_most_covering(tmp_path):
    """tests/data/mug_reconstruction.npz: the object stage's mesh of the mug's 20 s capture
    (`benchmarks/synth.py --objects mug`, then `benchmarks/tracking.py --raw benchmarks/out/raw
    --objects mug --keep ...`: its object/mesh.obj, 4000 faces), its cup's inside filled. The
    registration candidate that covers the most true points (fitness) has the handle on the other
    side of the cup; the alignment takes the one closest to the reconstruction (Chamfer)."""
    import trimesh

    from hoic.eval.tracking import align_to_true, chamfer_mm, surface_distance, surface_points
    from hoic.synth.objects import write_true_mesh
    from hoic.testing import shapes

    with np.load(Path(__file__).parent / "data" / "mug_reconstruction.npz") as z:
        rec = trimesh.Trimesh(z["vertices"].astype(float), z["faces"], process=False)
    entry = shapes.write_mesh_object(tmp_path, "mug", test_capture="clip", mass=0.05)
    write_true_mesh(tmp_path / "mug" / "mesh.obj", entry)  # as rule demo_mesh repairs the STL
    true = trimesh.load(tmp_path / "mug" / "mesh.obj", force="mesh")
    T, _ = align_to_true(rec, true)
    aligned = true.copy()
    aligned.apply_transform(T)
    assert chamfer_mm(rec, aligned) < 3.0  # the covering candidate: 3.4 mm
    # the true handle (the surface beyond the cup) lies on the reconstruction's, not across the cup
    pts = surface_points(true, 5000, 3)
    handle = pts[pts[:, 0] > true.bounds[0, 0] + 2e-3 * shapes.MUG_R + 3e-3]
    d = 1e3 * surface_distance(handle @ T[:3, :3].T + T[:3, 3], rec)
    assert np.median(d) < 12.0  # the covering candidate: 25 mm


def test_alignment_to_the_true_mesh_does_not_depend_on_the_order_of_the_mesh_file(tmp_path):
    """The same reconstruction with its vertices and faces in another order (as another run of the
    object stage writes it) must be reported at the same Chamfer distance: feature matching (FPFH +
    RANSAC) took another of the cup's local optima from some orders (2.8 against 3.3 mm here)."""
    import trimesh

    from hoic.eval.tracking import align_to_true, chamfer_mm
    from hoic.synth.objects import write_true_mesh
    from hoic.testing import shapes

    with np.load(Path(__file__).parent / "data" / "mug_reconstruction.npz") as z:
        rec = trimesh.Trimesh(z["vertices"].astype(float), z["faces"], process=False)
    entry = shapes.write_mesh_object(tmp_path, "mug", test_capture="clip", mass=0.05)
    write_true_mesh(tmp_path / "mug" / "mesh.obj", entry)
    true = trimesh.load(tmp_path / "mug" / "mesh.obj", force="mesh")
    distances = []
    for k in range(3):
        rng = np.random.default_rng(k)
        order = rng.permutation(len(rec.vertices))
        faces = np.argsort(order)[rec.faces][rng.permutation(len(rec.faces))]
        copy = trimesh.Trimesh(rec.vertices[order], faces, process=False)
        T, _ = align_to_true(copy, true)
        aligned = true.copy()
        aligned.apply_transform(T)
        distances.append(chamfer_mm(copy, aligned))
    assert max(distances) - min(distances) < 0.1, distances
