"""One canonical object frame: surface registration, the principal frame, the object model from a
tracked clip, and kinematic.npz in the canonical frame."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from hoic import config, geometry
from hoic.capture import CaptureError, load_object_yaml, save_npz
from hoic.eval.tracking import chamfer_mm
from hoic.object.canonical import build_object, principal_frame, register_clouds, write_kinematic
from hoic.synth.objects import make_mesh


def test_register_clouds_recovers_a_rigid_transform_of_a_partial_surface():
    mesh = make_mesh("banana", (41, 73, 191))
    pts, idx = trimesh.sample.sample_surface(mesh, 6000, seed=0)
    normals = mesh.face_normals[idx]
    T = np.eye(4)
    T[:3, :3] = geometry.rotvec_to_mat(np.array([0.4, -1.1, 2.0]))
    T[:3, 3] = [0.3, -0.1, 0.05]
    # the source sees only the half with x > -5 mm (a partial view), the target everything
    keep = pts[:, 0] > -0.005
    src = pts[keep]
    tgt = geometry.transform_points(T, pts)
    T_est, fit, rmse = register_clouds(src, tgt, src_normals=normals[keep], voxel_m=0.003)
    moved = geometry.transform_points(T_est, src)
    err = np.linalg.norm(moved - geometry.transform_points(T, src), axis=1)
    assert fit > 0.9 and rmse < 0.002
    assert np.median(err) < 0.002, np.median(err)


def test_principal_frame_is_centred_and_axis_aligned():
    box = make_mesh("box", (39, 61, 106))
    R = geometry.rotvec_to_mat(np.array([0.3, 0.7, -0.2]))
    Tw = np.eye(4)
    Tw[:3, :3], Tw[:3, 3] = R, [0.1, 0.2, 0.3]
    moved = box.copy()
    moved.apply_transform(Tw)
    moved.apply_transform(principal_frame(moved))
    np.testing.assert_allclose(np.sort(moved.extents), np.sort(box.extents), atol=1e-6)
    np.testing.assert_allclose(moved.extents, [0.039, 0.061, 0.106], atol=1e-6)  # x smallest, z largest
    np.testing.assert_allclose(moved.bounds.mean(axis=0), 0, atol=1e-6)


def test_build_object_and_kinematic_from_a_tracked_clip(tracked_clip, tmp_path):
    cfg = dict(config.load("config.yaml")["object_model"], max_convex_hull=4, coacd_time_limit_s=5)
    cap = tracked_clip["capture"]
    meta = load_object_yaml(cap.parent)
    s = build_object({cap.name: tracked_clip["fusion"]}, meta, tmp_path / "object", **cfg)
    out = tmp_path / "object"
    assert (out / "object.xml").is_file() and (out / "mesh.obj").is_file()
    parts = sorted((out / "collision").glob("part_*.obj"))
    assert 1 <= len(parts) <= 4 and s["mass_g"] > 20.9
    mesh = trimesh.load(out / "mesh.obj", force="mesh")
    assert mesh.is_watertight
    frames = json.loads((out / "frames.json").read_text())
    assert frames["reference"] == cap.name and frames["registration_fitness"][cap.name] > 0.8
    # kinematic.npz: object_pose = world_from_local @ local_from_canonical, other keys kept
    write_kinematic(tracked_clip["track"], out, cap.name, tmp_path / "kinematic.npz")
    kin = dict(np.load(tmp_path / "kinematic.npz"))
    tr = dict(np.load(tracked_clip["track"]))
    C = np.asarray(frames["canonical_from_local"][cap.name])
    want = geometry.pose_to_mat(tr["object_pose_local"]) @ np.linalg.inv(C)
    np.testing.assert_allclose(geometry.pose_to_mat(kin["object_pose"]), want, atol=1e-9)
    keys = ("hand_pose", "fit_residual", "lost", "timestamps", "fps", "K", "width", "height",
            "world_from_camera")
    assert all(k in kin for k in keys)
    # the reconstructed surface, placed by the first frame's true pose, lies on the true mesh: the
    # box is seen from one side only in this clip, so only the seen side is compared
    lab = dict(np.load(cap / "labels" / "labels.npz"))
    true_world = make_mesh("box", (39, 61, 106))
    true_world.apply_transform(geometry.pose_to_mat(lab["object_pose"][0]))
    est_world = mesh.copy()
    est_world.apply_transform(geometry.pose_to_mat(kin["object_pose"][0]))
    from scipy.spatial import cKDTree

    d = cKDTree(true_world.sample(20000, seed=0)).query(est_world.sample(5000, seed=1))[0]
    assert np.percentile(d, 50) < 0.003
    # refit to the object model from the clip's depth (config kinematic): the well-tracked box stays
    # where the tracker had it, to the model's accuracy, and its surface still lies on the true one
    refit = dict(config.load("config.yaml")["kinematic"], enabled=True)
    s = write_kinematic(tracked_clip["track"], out, cap.name, tmp_path / "refit.npz", capture_dir=cap, refit=refit)
    ref = dict(np.load(tmp_path / "refit.npz"))
    assert s["refit_frames"] >= 0.9 * len(ref["object_pose"]) and "object_mask_bits" not in ref
    shift = np.linalg.norm(ref["object_pose"][:, :3] - kin["object_pose"][:, :3], axis=1)
    assert np.median(shift) < 0.003, shift
    est_world = mesh.copy()
    est_world.apply_transform(geometry.pose_to_mat(ref["object_pose"][0]))
    d = cKDTree(true_world.sample(20000, seed=0)).query(est_world.sample(5000, seed=1))[0]
    assert np.percentile(d, 50) < 0.003
    # a track without the object masks (an older tracker's) is refused by name
    tr.pop("object_mask_bits")
    np.savez(tmp_path / "old_track.npz", **tr)
    with pytest.raises(CaptureError, match="old_track.npz: no object masks"):
        write_kinematic(tmp_path / "old_track.npz", out, cap.name, tmp_path / "k.npz", capture_dir=cap, refit=refit)


def test_chamfer_of_identical_and_shifted_meshes():
    a = make_mesh("box", (40, 60, 100))
    b = a.copy()
    b.apply_translation([0.002, 0, 0])
    assert chamfer_mm(a, a) < 0.5
    assert 0.5 < chamfer_mm(a, b) < 2.0


def test_write_kinematic_refuses_a_capture_without_frame(tracked_clip, tmp_path):
    import pytest

    from hoic.capture import CaptureError

    (tmp_path / "frames.json").write_text(json.dumps({"canonical_from_local": {}}))
    save_npz(tmp_path / "dummy.npz", x=np.zeros(1))
    with pytest.raises(CaptureError, match="has no canonical frame"):
        write_kinematic(tracked_clip["track"], tmp_path, "clip_000", tmp_path / "k.npz")
    assert not (tmp_path / "k.npz").exists()


def test_choose_reference_passes_over_a_capture_whose_surface_slid():
    """A capture whose tracker slid for a stretch fused its side twice, at two poses: the largest
    surface, and a wrong reference. The reference the other captures agree with is chosen, and
    the slid capture falls below the fusion's fitness threshold."""
    from hoic.object.canonical import choose_reference

    mesh = make_mesh("banana", (41, 73, 191))
    pts, idx = trimesh.sample.sample_surface(mesh, 8000, seed=1)
    normals = mesh.face_normals[idx]
    rng = np.random.default_rng(0)

    def view(direction, cos):  # what one capture's camera saw of the object, over its whole length
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        keep = normals @ d > cos
        return pts[keep], normals[keep]

    def local(p, n, rotvec):  # in the capture's own object frame
        R = geometry.rotvec_to_mat(np.asarray(rotvec, float))
        return p @ R.T + rng.normal(0, 0.01, 3), n @ R.T

    fusions = {}
    for name, d, rv in [("a", [1, 0, 0.2], [0.3, 0.1, 0.5]), ("b", [0.2, 1, 0], [-0.4, 0.2, 1.0]),
                        ("c", [-0.6, 0.8, 0], [0.1, -0.9, 0.2])]:  # fmt: skip
        p, n = view(d, -0.5)
        lp, ln = local(p, n, rv)
        fusions[name] = {"cloud_points": lp, "cloud_normals": ln}
    # the slid capture: its side once where it was, once 25 degrees turned and 2 cm off
    p, n = view([0.7, 0.7, 0], 0.1)
    R_slid = geometry.rotvec_to_mat(np.array([np.radians(25), 0.0, 0.0]))
    fusions["slid"] = {
        "cloud_points": np.r_[p, p @ R_slid.T + [0.0, 0.02, 0.0]],
        "cloud_normals": np.r_[n, n @ R_slid.T],
    }
    assert max(fusions, key=lambda c: len(fusions[c]["cloud_points"])) == "slid"

    ref, _, fit = choose_reference(fusions, 0.85, 4, 0.004, 0)
    assert ref != "slid"
    assert fit["slid"] < 0.85
    assert all(fit[c] >= 0.85 for c in "abc"), fit


def test_build_object_refuses_key_frames_that_see_through_the_object(tracked_clip, tmp_path):
    """Key frames that see through the object they fused (here: every mask shifted off the box by
    a bad segmentation, so the fused surface is a patch of table) leave nothing after carving:
    one clear error naming the object, no half-written model (a mis-tracked lying cylinder left
    a 26-face model, then failed in the alignment with "too few points")."""
    cfg = dict(config.load("config.yaml")["object_model"], max_convex_hull=4, coacd_time_limit_s=5)
    cap = tracked_clip["capture"]
    f = dict(np.load(tracked_clip["fusion"]))
    f["mask"] = np.roll(f["mask"], 30, axis=2)
    bad = tmp_path / "fusion.npz"
    save_npz(bad, **f)
    with pytest.raises(CaptureError, match=r"object: free-space carving left \d+ % .*box"):
        build_object({cap.name: bad}, load_object_yaml(cap.parent), tmp_path / "object", **cfg)
    assert not (tmp_path / "object").exists()
