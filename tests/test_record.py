"""Recordings: a capture's .rrd is written (atomically) and reads back with every entity."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from builders import write_eval_capture, write_eval_object

from hoic import record
from hoic.capture import save_npz
from hoic.evaluate import evaluate_file


def test_capsule_frames_turn_z_onto_the_segment():
    from hoic import geometry

    a = np.array([[0.0, 0, 0], [1, 2, 3], [0, 0, 1], [0, 0, 0]])
    b = np.array([[0.0, 0, 2], [1, 2, 4.5], [0, 0, 0], [0.3, -0.4, 0]])
    length, q = record.capsule_frames(a, b)
    np.testing.assert_allclose(length, [2.0, 1.5, 1.0, 0.5])
    z = geometry.quat_to_mat(q)[:, :, 2]
    np.testing.assert_allclose(z * length[:, None], b - a, atol=1e-12)


def test_recording_round_trip(tmp_path):
    T = 4
    obj = write_eval_object(tmp_path / "work" / "box" / "object")
    cap = write_eval_capture(tmp_path / "raw" / "box" / "cap", T)
    pose = np.zeros((T, 26))
    pose[:, :3] = [0.0, 0.0, 0.15]
    obj_pose = np.tile([0.0, 0.0, 0.019, 1.0, 0.0, 0.0, 0.0], (T, 1))
    kin = tmp_path / "work" / "box" / "cap" / "kinematic.npz"
    save_npz(kin, hand_pose=pose, object_pose=obj_pose, world_from_camera=np.eye(4))
    refined = tmp_path / "results" / "box" / "cap" / "refined.npz"
    save_npz(
        refined,
        hand_pose=pose + 0.001,
        object_pose=obj_pose,
        contact_frame=np.array([0, 0, 2]),
        contact_pos=np.array([[0.0, 0, 0.04], [0.01, 0, 0.04], [0, 0.01, 0.04]]),
        contact_normal=np.tile([0.0, 0, -1], (3, 1)),
        contact_force=np.tile([0.0, 0, -0.1], (3, 1)),
        net_contact_force=np.zeros((T, 3)),
        net_contact_torque=np.zeros((T, 3)),
        compensation_force=np.full((T, 3), 0.01),
        compensation_torque=np.zeros((T, 3)),
        residual_force=np.zeros((T, 3)),
        residual_torque=np.zeros((T, 3)),
        resets=np.array([False, True, False, False]),
    )
    evals = {}
    for method, traj in (("kinematic", kin), ("hoic", refined)):
        evals[method] = tmp_path / "results" / "box" / "cap" / f"eval_{method}.npz"
        evaluate_file(traj, kin, cap, obj, evals[method], method=method)
    out = tmp_path / "results" / "box" / "cap.rrd"
    record.record_file(out, cap, kin, refined, obj, evals, point_stride=8)
    assert out.is_file() and not list(out.parent.glob(".*tmp*"))  # renamed into place, no leftovers
    ents = record.recording_entities(out)
    for e in (
        "/world/camera",
        "/world/camera/image",
        "/world/depth_points",
        "/world/kinematic/hand/capsules",
        "/world/hoic/hand/capsules",
        "/world/hoic/hand/palm",
        "/world/kinematic/object",
        "/world/kinematic/object/mesh",
        "/world/hoic/object/mesh",
        "/world/hoic/contacts",
        "/world/hoic/contacts/forces",
        "/world/hoic/wrench/compensation_force",
        "/world/hoic/wrench/residual_torque",
        "/world/hoic/resets",
        "/metrics/hoic/obj_acc",
        "/metrics/kinematic/plausible",
    ):
        assert e in ents, f"{e} missing from the recording ({sorted(ents)})"
    assert ents["/world/hoic/hand/capsules"] == T
    viewer = Path(sys.executable).with_name("rerun")  # the rerun CLI of rerun-sdk: the file loads
    if viewer.is_file():
        subprocess.run([str(viewer), "rrd", "verify", str(out)], check=True, capture_output=True)
    assert ents["/metrics/hoic/obj_acc"] == T - 2  # NaN at the first and last frame is left out
