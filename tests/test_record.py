"""Recordings and review videos: a capture's .rrd and .mp4 are written (atomically) and read back with
rerun's own reader: the blueprint and its views, the ground truth, every source's projections on the
image, one plot per metric holding every method, only the frame and time timelines, few chunks;
the video has one frame per capture frame and opens with OpenCV."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import rerun as rr
from builders import eval_intrinsics, write_eval_capture, write_eval_object

from hoic import hand, record
from hoic.capture import save_npz
from hoic.eval import metrics
from hoic.eval.evaluate import SERIES

T = 6


def test_capsule_frames_turn_z_onto_the_segment():
    from hoic import geometry

    a = np.array([[0.0, 0, 0], [1, 2, 3], [0, 0, 1], [0, 0, 0]])
    b = np.array([[0.0, 0, 2], [1, 2, 4.5], [0, 0, 0], [0.3, -0.4, 0]])
    length, q = record.capsule_frames(a, b)
    np.testing.assert_allclose(length, [2.0, 1.5, 1.0, 0.5])
    z = geometry.quat_to_mat(q)[:, :, 2]
    np.testing.assert_allclose(z * length[:, None], b - a, atol=1e-12)


def test_outline_of_overlapping_triangles_is_the_silhouette():
    # a square as 2 triangles plus 2 more covering it again (a closed mesh covers it twice)
    sq = np.array([[10.0, 10], [30, 10], [30, 30], [10, 30]])
    tri = np.stack(
        [sq[[0, 1, 2]], sq[[0, 2, 3]], sq[[0, 1, 3]], sq[[1, 2, 3]], [[np.nan, 0], [1, 1], [2, 2]]]
    )
    (out,) = record.outline_px(tri, 40, 40)
    assert cv2.contourArea(out.astype(np.float32)) == pytest.approx(400, rel=0.05)
    assert record.outline_px(tri + 100, 40, 40) == []  # outside the image: nothing


def test_scales_and_video_crop():
    assert [record.nice_scale(x) for x in (0.034, 0.1, 0.11, 3.0, 7.0)] == pytest.approx(
        [0.05, 0.1, 0.2, 5, 10]
    )
    assert record.video_crop(np.array([[300.0, 200], [340, 230]]), 640, 480) == (240, 155, 160, 120)
    assert record.video_crop(np.zeros((0, 2)), 640, 480) == (0, 0, 640, 480)
    x0, y0, w, h = record.video_crop(np.array([[0.0, 0], [639, 479], [np.nan, 1]]), 640, 480)
    assert (x0, y0, w, h) == (0, 0, 640, 480)


def _capture_with_labels(root: Path) -> tuple[Path, Path, dict, np.ndarray]:
    """A labelled capture of a box on the table and a hand above it, its object model and true mesh."""
    obj = write_eval_object(root / "work" / "box" / "object")
    intr = eval_intrinsics()
    gt_pose = np.zeros((T, 26))
    gt_pose[:, :3] = [0.0, 0.0, 0.15]
    gt_pose[:, 0] += np.linspace(0, 0.02, T)
    gt_obj = np.tile([0.0, 0.0, 0.02, 1.0, 0.0, 0.0, 0.0], (T, 1))
    tips = hand.HandKinematics().forward(gt_pose).tip_pos
    masks = [np.zeros((intr.height, intr.width), bool) for _ in range(T)]
    for m in masks:
        m[50:70, 70:90] = True
    labels = {
        "hand_pose": gt_pose,
        "object_pose": gt_obj,
        "fingertips_3d": tips,
        "fingertips_px": metrics.project_points(tips, intr.K, intr.world_from_camera),
        "contact_frame": np.array([0, 1, 1, 4]),
        "contact_pos": np.tile([0.0, 0.0, 0.04], (4, 1)),
        "contact_force": np.tile([0.0, 0.0, -0.2], (4, 1)),
    }
    cap = write_eval_capture(root / "raw" / "box" / "cap", T, labels=labels, masks=masks, intr=intr)
    true_mesh = root / "raw" / "box" / "mesh.obj"
    shutil.copy(obj / "mesh.obj", true_mesh)
    return cap, obj, labels, true_mesh


def _trajectories(root: Path, labels: dict) -> dict[str, Path]:
    pose, obj_pose = labels["hand_pose"], labels["object_pose"]
    out = {}
    for i, m in enumerate(("kinematic", "heuristic")):
        out[m] = root / "work" / "box" / "cap" / f"{m}.npz"
        save_npz(out[m], hand_pose=pose + 0.003 * (i + 1), object_pose=obj_pose, world_from_camera=np.eye(4))
    out["hoic"] = root / "results" / "box" / "cap" / "refined.npz"
    save_npz(
        out["hoic"],
        hand_pose=pose - 0.002,
        object_pose=obj_pose,
        contact_frame=np.array([0, 0, 2]),
        contact_pos=np.array([[0.0, 0, 0.04], [0.01, 0, 0.04], [0, 0.01, 0.04]]),
        contact_normal=np.tile([0.0, 0, -1], (3, 1)),
        contact_force=np.tile([0.0, 0, -0.1], (3, 1)),
        net_contact_force=np.full((T, 3), 0.05),
        net_contact_torque=np.zeros((T, 3)),
        compensation_force=np.full((T, 3), 0.01),
        compensation_torque=np.zeros((T, 3)),
        residual_force=np.full((T, 3), 1e-4),
        residual_torque=np.zeros((T, 3)),
        resets=np.array([False, True, False, False, True, False]),
        reset_reason=np.array(["", "deviation", "", "", "deviation", ""]),
    )
    return out


def _evaluations(root: Path) -> dict[str, Path]:
    """Evaluation files as the evaluate stage writes them (SERIES (T,), NaN where undefined)."""
    out = {}
    rng = np.random.default_rng(0)
    for m in ("kinematic", "heuristic", "hoic"):
        series = {k: rng.uniform(0, 5, T) for k in SERIES}
        series["obj_acc"][[0, -1]] = np.nan
        series["resets"][:] = np.nan if m != "hoic" else [0, 1, 0, 0, 1, 0]
        out[m] = root / "results" / "box" / "cap" / f"eval_{m}.npz"
        save_npz(out[m], **series)
    return out


def _rows(path: Path, entity: str, component: str) -> dict[int, list]:
    """frame -> the component's values at that frame (rerun's reader)."""
    out = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        d = chunk.to_record_batch().to_pydict()
        if component in d:
            out.update(dict(zip(d["frame"], d[component], strict=True)))
    return out


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("rec")
    (root / "raw" / "box").mkdir(parents=True)
    cap, obj, labels, true_mesh = _capture_with_labels(root)
    trajs = _trajectories(root, labels)
    evals = _evaluations(root)
    out = root / "results" / "box" / "cap.rrd"
    video = out.with_suffix(".mp4")
    t0 = time.time()
    record.record_file(
        out, cap, trajs["kinematic"], trajs["hoic"], obj, evals,
        heuristic=trajs["heuristic"], true_mesh=true_mesh, video=video,
    )  # fmt: skip
    return {"out": out, "video": video, "labels": labels, "trajs": trajs, "seconds": time.time() - t0}


def test_recording_and_video_are_written_atomically(recorded):
    out, video = recorded["out"], recorded["video"]
    assert out.is_file() and video.is_file()
    assert not list(out.parent.glob(".*tmp*"))  # renamed into place, no leftovers
    assert recorded["seconds"] < 30
    viewer = Path(sys.executable).with_name("rerun")  # the rerun CLI of rerun-sdk: the file loads
    if viewer.is_file():
        subprocess.run([str(viewer), "rrd", "verify", str(out)], check=True, capture_output=True)


def test_blueprint_has_the_views(recorded):
    bp = record.recording_blueprint(recorded["out"])
    views = {(v["class"], v["origin"]): v for v in bp["views"]}
    assert ("3D", "/world") in views and bp["eye"], bp["views"]  # framed on hand and object
    assert "- /world/camera/overlay/**" in views[("3D", "/world")]["contents"]
    assert ("2D", "/world/camera") in views
    assert ("TextDocument", "/legend") in views
    assert ("TimeSeries", "/plots/wrench_force") in views and ("TimeSeries", "/plots/wrench_torque") in views
    for k in SERIES:  # one plot per metric
        assert ("TimeSeries", f"/plots/{k}") in views, k
    assert bp["timeline"] == "time"
    assert {"/world/heuristic", "/world/camera/overlay/heuristic", "/world/hoic/wrench/torque"} <= set(
        bp["hidden"]
    )


def test_recording_holds_every_source_and_plot(recorded):
    out = recorded["out"]
    ents = record.recording_entities(out)
    for src in ("ground_truth", "kinematic", "heuristic", "hoic"):
        for e in ("hand", "hand/palm", "object", "object/mesh"):
            assert f"/world/{src}/{e}" in ents, (src, e)
        for e in ("skeleton", "fingertips", "object"):  # projections on the camera image
            assert ents.get(f"/world/camera/overlay/{src}/{e}", 0) >= T, (src, e)
    for e in (
        "/world/camera/image",
        "/world/depth_camera/depth",
        "/world/camera/overlay/labels/fingertips",
        "/world/camera/overlay/labels/mask",
        "/world/ground_truth/contacts/forces",
        "/world/hoic/contacts/forces",
        "/world/hoic/wrench/force/residual",
        "/world/hoic/wrench/torque/net_contact",
        "/plots/wrench_force/compensation",
        "/plots/wrench_force/resets",
        "/legend",
    ):
        assert e in ents, e
    for k in SERIES:  # each metric's plot holds every method that has the series
        methods = ("hoic",) if k == "resets" else ("kinematic", "heuristic", "hoic")
        for m in methods:
            assert f"/plots/{k}/{m}" in ents, (k, m)
    assert ents["/plots/obj_acc/hoic"] == T - 2 + 1  # NaN frames left out; + the static style row
    assert ents["/world/camera/image"] == T
    timelines, chunks = record.recording_timelines(out)
    assert timelines == {"frame", "time"}  # no log_time
    assert chunks <= 2 * len(ents)  # batched: about one chunk per entity (+ its static style)


def test_projections_are_the_methods_fingertips(recorded):
    from hoic.eval.evaluate import load_trajectory

    intr = eval_intrinsics()
    out = recorded["out"]
    hp = load_trajectory(recorded["trajs"]["kinematic"])["hand_pose"]
    want = metrics.project_points(hand.HandKinematics().forward(hp).tip_pos, intr.K, intr.world_from_camera)
    got = _rows(out, "/world/camera/overlay/kinematic/fingertips", "Points2D:positions")
    assert sorted(got) == list(range(T))
    for t in range(T):  # rerun's pixel convention: centres at +0.5
        np.testing.assert_allclose(np.array(got[t]), want[t] + 0.5, atol=1e-3)
    labels = _rows(out, "/world/camera/overlay/labels/fingertips", "Points2D:positions")
    np.testing.assert_allclose(np.array(labels[2]), recorded["labels"]["fingertips_px"][2] + 0.5, atol=1e-3)
    mask = _rows(out, "/world/camera/overlay/labels/mask", "LineStrips2D:strips")
    (strip,) = mask[0]
    xs, ys = np.array(strip).T
    assert (xs.min(), xs.max(), ys.min(), ys.max()) == pytest.approx((70.5, 89.5, 50.5, 69.5), abs=0.6)
    resets = _rows(out, "/plots/wrench_force/resets", "Scalars:scalars")
    assert sorted(resets) == [1, 4]


def test_legend_states_the_scales(recorded):
    text = next(
        str(c.to_record_batch().to_pydict()["TextDocument:text"][0][0])
        for c in rr.chunk.RrdReader(str(recorded["out"])).stream()
        if c.entity_path == "/legend"
    )
    # box of 0.02 kg: m g = 0.196 N drawn 4-8 cm -> 0.05 N per cm
    assert "1 cm = 0.05 N" in text and "N m" in text
    assert "2 re-initialisations" in text and "deviation: 2" in text


def test_video_has_one_frame_per_capture_frame(recorded):
    cap = cv2.VideoCapture(str(recorded["video"]))
    assert cap.isOpened()
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == T
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    assert len(frames) == T
    h, w = frames[0].shape[:2]
    intr = eval_intrinsics()
    assert w == 3 * intr.width and h == intr.height + 32  # kinematic | heuristic | hoic, under titles
    # each panel shows its method's colour (the drawn skeleton) on the grey capture
    for i, m in enumerate(("kinematic", "heuristic", "hoic")):
        panel = frames[2][32:, i * intr.width : (i + 1) * intr.width].reshape(-1, 3).astype(int)
        c = np.array(record.COLOURS[m][::-1])
        assert (np.abs(panel - c).sum(axis=1) < 90).sum() > 20, m


def test_run_summary_names_what_the_run_made(tmp_path):
    res = tmp_path / "results" / "box"
    res.mkdir(parents=True)
    (res / "metrics.md").write_text("# Metrics: box\n\n| box | hoic |\n\nPer capture:\n\n| x |\n")
    (res / "test_000.rrd").write_bytes(b"x")
    (res / "test_000.mp4").write_bytes(b"x")
    text = record.run_summary(tmp_path / "results", [".snakemake/log/2000-01-01T000000.000000.snakemake.log"])
    assert "# Metrics: box" in text and "Per capture" not in text
    assert str(res / "test_000.rrd") in text and str(res / "test_000.mp4") in text
    late = record.run_summary(tmp_path / "results", [".snakemake/log/2999-01-01T000000.000000.snakemake.log"])
    assert "box" not in late


def test_old_rule_keywords_still_record(tmp_path):
    """A Snakemake run started before the video existed passes the old record section (fixed arrow
    scales, no video, no heuristic): it still records."""
    (tmp_path / "raw" / "box").mkdir(parents=True)
    cap, obj, labels, _ = _capture_with_labels(tmp_path)
    trajs = _trajectories(tmp_path, labels)
    out = tmp_path / "results" / "box" / "cap.rrd"
    cfg = dict(
        point_stride=8, max_depth=1.5, jpeg_quality=80, frame_stride=2, force_scale=0.1, torque_scale=2.0
    )
    record.record_file(out, cap, trajs["kinematic"], trajs["hoic"], obj, None, **cfg)
    ents = record.recording_entities(out)
    assert ents["/world/camera/image"] == T // 2 and "/world/heuristic/hand" not in ents
