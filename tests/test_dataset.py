"""Reference dataset (hoic/learn/dataset.py): clips, finite-difference velocities, file round trip, errors."""

from __future__ import annotations

import numpy as np
import pytest

from hoic import geometry
from hoic.capture import CaptureError, Intrinsics, save_npz, write_json
from hoic.learn import dataset
from hoic.testing.demo import demo_motion, demo_object


def spinning_motion(T=40, fps=30.0, w=(0.3, -0.5, 1.2), v=(0.1, 0.0, -0.2)):
    """Hand and object turning at constant world angular velocity w while translating at v."""
    t = np.arange(T) / fps
    R0 = geometry.rotvec_to_mat(np.array([0.4, 0.2, -0.3]))
    Rt = geometry.rotvec_to_mat(np.outer(t, w)) @ R0
    hand = np.zeros((T, 26))
    hand[:, :3] = np.outer(t, v)
    hand[:, 3:6] = geometry.mat_to_rotvec(Rt)
    hand[:, 6:] = 0.2 + 0.5 * t[:, None]  # fingers at 0.5 rad/s
    obj = np.zeros((T, 7))
    obj[:, :3] = 0.3 + np.outer(t, v)
    obj[:, 3:] = geometry.mat_to_quat(Rt)
    return hand, obj


def test_velocities_from_quaternion_differences_in_world_frame():
    hand, obj = spinning_motion()
    hv, ov = dataset.velocities(hand, obj, 30.0)
    np.testing.assert_allclose(hv[:, :3], [[0.1, 0.0, -0.2]] * 40, atol=1e-9)
    np.testing.assert_allclose(hv[:, 3:6], [[0.3, -0.5, 1.2]] * 40, atol=2e-3)  # world, not body frame
    np.testing.assert_allclose(hv[:, 6:], 0.5, atol=1e-9)
    np.testing.assert_allclose(ov[:, 3:], [[0.3, -0.5, 1.2]] * 40, atol=2e-3)
    # a quaternion sign flip (same rotation) does not disturb the angular velocity
    obj2 = obj.copy()
    obj2[10:, 3:] *= -1
    np.testing.assert_allclose(dataset.velocities(hand, obj2, 30.0)[1], ov, atol=1e-9)


def test_clips_split_at_lost_and_non_finite_frames():
    hand, obj = spinning_motion(T=30)
    lost = np.zeros(30, bool)
    lost[10] = True
    hand[20, 5] = np.nan
    assert dataset.split_clips(hand, obj, lost, 2) == [(0, 10), (11, 20), (21, 30)]
    assert dataset.split_clips(hand, obj, lost, 10) == [(0, 10)]


def write_gt_capture(root, name, hand, obj, fps=30.0):
    cap = root / name
    intr = Intrinsics(64, 48, 60.0, 60.0, 31.5, 23.5, 1000.0, fps, np.eye(4))
    write_json(cap / "intrinsics.json", intr.to_json())
    save_npz(cap / "labels" / "labels.npz", hand_pose=hand, object_pose=obj)
    return cap / "labels" / "labels.npz"


def test_package_ground_truth_round_trip(tmp_path):
    xml = demo_object(tmp_path / "object")
    h, o = demo_motion(frames=50)
    train = {
        "cap_a": write_gt_capture(tmp_path, "cap_a", h, o),
        "cap_b": write_gt_capture(tmp_path, "cap_b", h[:40], o[:40]),
    }
    test = {"cap_t": write_gt_capture(tmp_path, "cap_t", h, o)}
    out = tmp_path / "dataset.npz"
    ref = dataset.package(train, test, xml, out, source="ground_truth", table_height=0.0, min_clip_frames=30)
    back = dataset.load(out)
    assert back.captures == ["cap_a", "cap_b"] and back.test_captures == ["cap_t"]
    assert back.test_paths == [str(test["cap_t"])]
    assert back.clip_length.tolist() == [50, 40] and back.clip_start.tolist() == [0, 50]
    assert back.num_frames == 90 and back.fps == 30.0 and back.table_height == 0.0
    assert back.object_xml == str(xml) and back.source == "ground_truth"
    np.testing.assert_array_equal(back.hand_pose, ref.hand_pose)
    np.testing.assert_array_equal(back.object_vel, ref.object_vel)
    assert back.clip_end[49] == 49 and back.clip_end[50] == 89
    assert back.frame_index[50] == 0 and back.clip_capture.tolist() == [0, 1]
    # no table
    ref2 = dataset.package(train, {}, xml, tmp_path / "d2.npz", table_height=None, min_clip_frames=30)
    assert ref2.table_height is None and dataset.load(tmp_path / "d2.npz").table_height is None


def test_package_kinematic_splits_lost_frames(tmp_path):
    h, o = demo_motion(frames=80)
    lost = np.zeros(80, bool)
    lost[[30, 31, 70]] = True
    f = tmp_path / "kinematic.npz"
    save_npz(f, hand_pose=h, object_pose=o, lost=lost, fps=np.float64(30.0), fit_residual=np.zeros(80))
    ref = dataset.package(
        {"k": f}, {}, "object.xml", tmp_path / "d.npz", source="kinematic", min_clip_frames=20
    )
    assert ref.clip_length.tolist() == [30, 38]
    assert ref.frame_index[30] == 32  # the second clip starts after the lost frames


def test_package_leaves_out_tracked_captures_the_object_model_could_not_place(tmp_path):
    xml = demo_object(tmp_path / "object")
    h, o = demo_motion(frames=50)
    files = {}
    for c in ("placed", "unplaced"):
        files[c] = tmp_path / c / "kinematic.npz"
        save_npz(files[c], hand_pose=h, object_pose=o, lost=np.zeros(50, bool), fps=np.float64(30.0),
                 fit_residual=np.zeros(50))  # fmt: skip
    frames = xml.parent / "frames.json"
    frames.write_text('{"fused_captures": ["placed"]}')
    ref = dataset.package(files, {}, xml, tmp_path / "d.npz", source="kinematic", min_clip_frames=30)
    assert ref.captures == ["placed"] and ref.num_frames == 50
    # ground-truth references do not depend on the reconstructed object's registration
    gt = {c: write_gt_capture(tmp_path / "gt", c, h, o) for c in ("placed", "unplaced")}
    assert dataset.package(gt, {}, xml, tmp_path / "g.npz", source="ground_truth").captures == ["placed", "unplaced"]
    frames.unlink()  # an object model without the list (older frames.json): every capture
    assert dataset.package(files, {}, xml, tmp_path / "e.npz", source="kinematic").captures == ["placed", "unplaced"]


def test_package_bad_input_names_the_file(tmp_path):
    h, o = demo_motion(frames=40)
    bad = write_gt_capture(tmp_path, "bad", h[:, :20], o)
    with pytest.raises(CaptureError, match="bad/labels/labels.npz.*hand_pose"):
        dataset.package({"bad": bad}, {}, "x.xml", tmp_path / "d.npz")
    o2 = o.copy()
    o2[7, 3:] *= 2.0
    q = write_gt_capture(tmp_path, "quat", h, o2)
    with pytest.raises(CaptureError, match="quat/labels/labels.npz: frame 7: object quaternion"):
        dataset.package({"quat": q}, {}, "x.xml", tmp_path / "d.npz")
    with pytest.raises(CaptureError, match="missing"):
        dataset.package({"none": tmp_path / "none.npz"}, {}, "x.xml", tmp_path / "d.npz")
    short = write_gt_capture(tmp_path, "short", h[:5], o[:5])
    with pytest.raises(CaptureError, match="no clip of at least 30"):
        dataset.package({"short": short}, {}, "x.xml", tmp_path / "d.npz")
    f60 = write_gt_capture(tmp_path, "fast", h, o, fps=60.0)
    ok = write_gt_capture(tmp_path, "ok", h, o)
    with pytest.raises(CaptureError, match="different frame rates"):
        dataset.package({"fast": f60, "ok": ok}, {}, "x.xml", tmp_path / "d.npz")
    assert not (tmp_path / "d.npz").exists()


def test_reference_from_motion_clips_fingers_into_range():
    h, o = demo_motion(frames=10)
    h[:, 7] = 5.0  # index MCP flexion far beyond its 1.6 rad limit
    ref = dataset.Reference.from_motion(h, o, 30.0, "x.xml")
    assert ref.hand_pose[:, 7].max() == pytest.approx(1.6)


def test_hoic_package_command(tmp_path, capsys):
    from hoic.cli import main

    h, o = demo_motion(frames=40)
    f = write_gt_capture(tmp_path, "cap_a", h, o)
    (tmp_path / "config.yaml").write_text("seed: 0\npackage: {min_clip_frames: 10, source: ground_truth}\n")
    out = tmp_path / "d.npz"
    rc = main(["--config", str(tmp_path / "config.yaml"), "package", "x.xml", str(out), "--train", str(f)])
    assert rc == 0 and "1 clips, 40 frames" in capsys.readouterr().out
    assert dataset.load(out).captures == ["cap_a"]
    rc = main(
        ["--config", str(tmp_path / "config.yaml"), "package", "x.xml", str(out), "--train", "nope.npz"]
    )
    assert rc == 2 and "nope.npz: missing" in capsys.readouterr().err
