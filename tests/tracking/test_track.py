"""track_capture end to end on a short rendered clip: accuracy against its labels, the output
format, and every bad input of the issue (clear errors naming the capture, or flagged frames)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from clips import write_clip

from hoic import config, geometry
from hoic.capture import CaptureError, load_object_yaml, write_png
from hoic.hand import HandKinematics
from hoic.tracking.track import TrackingError, load_track, track_capture

CFG = config.load("config.yaml")["tracking"]


def test_tracking_errors_under_thresholds(tracked_clip):
    tr = load_track(tracked_clip["track"])
    cap = tracked_clip["capture"]
    lab = dict(np.load(cap / "labels" / "labels.npz"))
    T = len(lab["hand_pose"])
    assert tr["hand_pose"].shape == (T, 26) and tr["object_pose_local"].shape == (T, 7)
    assert not tr["lost"].any()
    tips = HandKinematics().forward(tr["hand_pose"]).tip_pos
    err_mm = np.linalg.norm(tips - lab["fingertips_3d"], axis=-1) * 1e3
    assert np.median(err_mm) < 8.0, np.median(err_mm, axis=0)
    px = geometry.transform_points(np.linalg.inv(tr["world_from_camera"]), tips)
    K = tr["K"]
    uv = np.stack([K[0, 0] * px[..., 0] / px[..., 2] + K[0, 2], K[1, 1] * px[..., 1] / px[..., 2] + K[1, 2]],
                  axis=-1)
    assert np.median(np.linalg.norm(uv - lab["fingertips_px"], axis=-1)) < 8.0
    # the object frame is the capture's own: compare motions relative to the first frame
    est, gt = geometry.pose_to_mat(tr["object_pose_local"]), geometry.pose_to_mat(lab["object_pose"])
    rel = est @ np.linalg.inv(est[0]) @ gt[0]
    pos = np.linalg.norm(rel[:, :3, 3] - gt[:, :3, 3], axis=1)
    rot = np.degrees(geometry.rot_angle_between(rel[:, :3, :3], gt[:, :3, :3]))
    assert np.median(pos) < 0.005 and np.median(rot) < 3.0
    assert tr["fit_residual"].max() < 0.004
    for k in ("hand_lost", "object_lost", "timestamps", "object_fitness"):
        assert tr[k].shape == (T,)
    assert tr["K"].shape == (3, 3) and int(tr["width"]) == 640 and tr["world_from_camera"].shape == (4, 4)


def test_fusion_key_frames_lie_on_the_object(tracked_clip):
    """Each key frame's object depth, back-projected with K_proc, lands on the capture's own TSDF
    surface through its camera_from_local, and on the true mesh through the true pose of its frame."""
    import trimesh
    from scipy.spatial import cKDTree

    f = load_track(tracked_clip["fusion"])
    cap = tracked_clip["capture"]
    true_pose = geometry.pose_to_mat(np.load(cap / "labels" / "labels.npz")["object_pose"])
    true_surface = cKDTree(trimesh.load(cap.parent / "mesh.obj", force="mesh").sample(20000, seed=0))
    assert f["depth"].dtype == np.uint16 and f["depth"].shape[1:] == (240, 320)
    assert len(f["frames"]) == len(f["depth"]) >= 5 and (np.diff(f["frames"]) > 0).all()
    assert not load_track(tracked_clip["track"])["object_lost"][f["frames"]].any()
    K, surface = f["K_proc"], cKDTree(f["cloud_points"])
    rng = np.random.default_rng(0)
    for k, i in enumerate(f["frames"]):
        v, u = np.nonzero(f["mask"][k] & (f["depth"][k] > 0))
        assert len(v) > 100
        pick = rng.choice(len(v), min(len(v), 300), replace=False)
        v, u = v[pick], u[pick]
        z = f["depth"][k][v, u] * 1e-3
        cam = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=1)
        local = geometry.transform_points(np.linalg.inv(f["camera_from_local"][k]), cam)
        assert np.median(surface.query(local)[0]) < 0.003, i
        in_true = geometry.transform_points(np.linalg.inv(true_pose[i]) @ f["world_from_camera"], cam)
        assert np.median(true_surface.query(in_true)[0]) < 0.003, i


@pytest.fixture(scope="module")
def short_clips(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad")
    return {
        "ok": write_clip(root / "a", n=12),
        "no_hand": write_clip(root / "b", n=6, hand_visible=False),
        "no_object": write_clip(root / "c", n=6, object_visible=False),
    }


def _track(cap, out):
    return track_capture(cap, load_object_yaml(cap.parent), out / "t.npz", out / "f.npz", **CFG)


def _copy(src, dst):
    shutil.copytree(src.parent, dst)
    return dst / src.name


def test_hand_never_appears_is_a_clear_error(short_clips, tmp_path):
    cap = short_clips["no_hand"]
    with pytest.raises(TrackingError, match=f"{cap}: the hand was never found"):
        track_capture(cap, load_object_yaml(cap.parent), tmp_path / "t.npz", tmp_path / "f.npz", **CFG)
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_object_never_segmented_is_a_clear_error(short_clips, tmp_path):
    cap = short_clips["no_object"]
    with pytest.raises(TrackingError, match=f"{cap}: the object was never segmented"):
        track_capture(cap, load_object_yaml(cap.parent), tmp_path / "t.npz", tmp_path / "f.npz", **CFG)
    assert not list(tmp_path.iterdir())


def test_zero_depth_frames_are_flagged_lost(short_clips, tmp_path):
    cap = _copy(short_clips["ok"], tmp_path / "raw")
    for i in (6, 7):
        write_png(cap / "depth" / f"{i:06d}.png", np.zeros((480, 640), np.uint16))
    track_capture(cap, load_object_yaml(cap.parent), tmp_path / "t.npz", tmp_path / "f.npz", **CFG)
    tr = load_track(tmp_path / "t.npz")
    assert tr["lost"][[6, 7]].all() and not tr["lost"][[5, 8, 11]].any()
    np.testing.assert_array_equal(tr["hand_pose"][6], tr["hand_pose"][5])  # held, not invented


def test_all_zero_depth_is_a_clear_error(short_clips, tmp_path):
    cap = _copy(short_clips["ok"], tmp_path / "raw")
    for f in (cap / "depth").iterdir():
        write_png(f, np.zeros((480, 640), np.uint16))
    with pytest.raises(TrackingError, match="depth is zero everywhere in all 12 frames"):
        _track(cap, tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_intrinsics_not_matching_the_images_names_the_file(short_clips, tmp_path):
    cap = _copy(short_clips["ok"], tmp_path / "raw")
    d = json.loads((cap / "intrinsics.json").read_text())
    d["width"], d["height"] = 320, 240
    (cap / "intrinsics.json").write_text(json.dumps(d))
    with pytest.raises(CaptureError, match=r"000000\.png: image is 640x480 but .*json says 320x240"):
        _track(cap, tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_without_world_from_camera_the_table_defines_the_world(short_clips, tmp_path):
    cap = _copy(short_clips["ok"], tmp_path / "raw")
    d = json.loads((cap / "intrinsics.json").read_text())
    true = np.asarray(d.pop("world_from_camera"))
    (cap / "intrinsics.json").write_text(json.dumps(d))
    track_capture(cap, load_object_yaml(cap.parent), tmp_path / "t.npz", tmp_path / "f.npz", **CFG)
    tr = load_track(tmp_path / "t.npz")
    assert bool(tr["world_estimated"])
    W = tr["world_from_camera"]
    # gravity direction and camera height agree with the true world (yaw and x/y origin are free)
    assert np.degrees(np.arccos(np.clip(W[2, :3] @ true[2, :3], -1, 1))) < 1.5
    assert W[2, 3] == pytest.approx(true[2, 3], abs=0.005)
    assert not tr["hand_lost"][4:].any()
