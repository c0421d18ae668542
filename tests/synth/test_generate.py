"""``hoic synth`` end to end on a 1-second clip: a valid capture in the documented format, the
capture protocol's first second, depth within the sensor model of mj_ray's z-depth, labels
consistent with the images, byte-identical regeneration, and the never-overwrite rule."""

from __future__ import annotations

import json
import shutil

import cv2
import mujoco
import numpy as np
import pytest
import trimesh

from hoic import camera
from hoic.capture import Capture, CaptureError, validate_object
from hoic.hand import HandKinematics, pose_to_qpos
from hoic.synth import scene
from hoic.synth.generate import build_object_model, generate_capture
from hoic.synth.sensor import axial_sigma


def test_capture_is_valid_and_complete(short_capture):
    assert validate_object(short_capture.parent) == []
    cap = Capture.open(short_capture)
    assert len(cap) == 30 and cap.intrinsics.width == 640 and cap.intrinsics.fps == 30
    assert cap.intrinsics.world_from_camera is not None
    lab = cap.labels()
    assert lab["fingertips_px"].shape == (30, 5, 2) and lab["hand_pose"].shape == (30, 26)
    assert np.allclose(lab["fingertips_px"], camera.project(lab["fingertips_3d"], cap.intrinsics))
    meta = json.loads((short_capture / "labels" / "synth.json").read_text())
    assert (
        meta["generator"] == "hoic.synth" and meta["seed"] == 7 and meta["program"][0]["name"] == "hold_open"
    )


def test_protocol_first_second(short_capture):
    """Open hand, palm to the camera, fingers up, >= 10 cm from the object, held still."""
    cap = Capture.open(short_capture)
    lab = cap.labels()
    kin = HandKinematics()
    fk = kin.forward(lab["hand_pose"])
    R = fk.body_rot[:, 0]  # palm frame: y = fingers, -z = palm normal
    to_cam = cap.intrinsics.world_from_camera[:3, 3] - fk.body_pos[:, 0]
    to_cam /= np.linalg.norm(to_cam, axis=1, keepdims=True)
    assert (np.einsum("ti,ti->t", -R[..., 2], to_cam) > 0.6).all()
    assert (R[..., 1] @ np.array([0, 0, 1.0]) > 0.8).all()
    assert (np.abs(lab["hand_pose"][:, 7::4]) < 0.3).all()  # MCP flexion: fingers extended
    tips = lab["fingertips_3d"]
    assert np.abs(tips - tips[0]).max() < 0.005
    mesh = trimesh.load(short_capture.parent / "mesh.obj", force="mesh")
    from hoic.geometry import quat_to_mat

    op = lab["object_pose"][0]
    surf = trimesh.sample.sample_surface(mesh, 2000, seed=0)[0] @ quat_to_mat(op[3:]).T + op[:3]
    a, b, r = kin.capsules_world(kin.forward(lab["hand_pose"][0]))
    s = np.linspace(0, 1, 9)[None, :, None]
    pts = (a[:, None] + s * (b - a)[:, None]).reshape(-1, 3)
    gap = np.linalg.norm(pts[:, None] - surf[None], axis=-1) - np.repeat(r, 9)[:, None]
    assert gap.min() > 0.095
    assert (np.asarray(Capture.open(short_capture).object_mask(0)).sum()) > 500  # object in view


def test_depth_matches_mj_ray_within_the_noise_model(short_capture, synth_cfg, tmp_path):
    """The stored depth of frame 0 vs mj_ray's z-depth through the same pixels of the labelled
    world: within 4 sigma_z(z) + quantisation wherever the sensor returned depth."""
    cap = Capture.open(short_capture)
    lab = cap.labels()
    mesh = trimesh.load(short_capture.parent / "mesh.obj", force="mesh")
    build_object_model(
        mesh, {"name": "box", "mass": 0.021}, tmp_path / "object", synth_cfg["coacd_threshold"]
    )
    app = scene.Appearance(
        (0.8, 0.6, 0.5), (0.8, 0.2, 0.2), (0.1, 0.1, 0.1), (0.6, 0.5, 0.3), (0.7,) * 3, (0, -0.5, -1.0), 0
    )
    sc = scene.build_scene(tmp_path / "object", cap.intrinsics, app, synth_cfg["gains"], synth_cfg["skin"])
    d = mujoco.MjData(sc.model)
    d.qpos[:27] = pose_to_qpos(lab["hand_pose"][0])
    d.qpos[sc.object_qpos] = lab["object_pose"][0]
    mujoco.mj_forward(sc.model, d)
    depth = cap.depth(0)
    groups = np.zeros(6, np.uint8)
    groups[list(scene.RENDER_GROUPS)] = 1
    axis = cap.intrinsics.world_from_camera[:3, 2]
    u, v = np.meshgrid(np.arange(5, 640, 17), np.arange(5, 480, 13))
    uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)
    origin, dirs = camera.pixel_rays(uv, cap.intrinsics)
    gid = np.zeros(1, np.int32)
    err, tol, valid = [], [], 0
    for (pu, pv), dvec in zip(uv.astype(int), dirs, strict=True):
        dist = mujoco.mj_ray(sc.model, d, origin, dvec, groups, 1, -1, gid)
        z = dist * float(dvec @ axis)
        if dist < 0 or z > 1.4:
            continue
        # away from depth edges (lateral jitter moves those by a pixel)
        near = [
            mujoco.mj_ray(
                sc.model,
                d,
                origin,
                camera.pixel_rays(np.array([[pu + du, pv + dv]], float), cap.intrinsics)[1][0],
                groups,
                1,
                -1,
                gid,
            )
            for du, dv in ((-2, 0), (2, 0), (0, -2), (0, 2))
        ]
        if min(near) < 0 or max(near) - min(near) > 0.01:
            continue
        if depth[pv, pu] == 0:
            continue
        valid += 1
        err.append(abs(depth[pv, pu] - z))
        tol.append(4 * axial_sigma(z) + 0.0006)
    err, tol = np.array(err), np.array(tol)
    assert valid > 400
    assert np.mean(err < tol) > 0.97
    assert np.median(err) < 0.003


def test_mask_is_the_visible_object(short_capture):
    """Inside the mask the image has the object's colour hint (in rg chromaticity, which shading
    leaves alone); outside it almost nothing has."""
    cap = Capture.open(short_capture)
    m = cap.object_mask(0)
    img = cap.color(0).astype(float) + 1.0
    rg = img[..., :2] / img.sum(axis=-1, keepdims=True)
    hint = np.array([200, 60, 45], float)
    hint_rg = hint[:2] / hint.sum()
    assert np.linalg.norm(np.median(rg[m], axis=0) - hint_rg) < 0.06
    assert np.mean(np.linalg.norm(rg[~m] - hint_rg, axis=-1) < 0.06) < 0.02


def test_regeneration_is_byte_identical_and_seed_dependent(
    short_capture, synth_cfg, tmp_path, demo_object, read_tree
):
    before = read_tree(short_capture)
    generate_capture(short_capture.parent, "clip", 1.0, 7, **synth_cfg)  # ours: may be replaced
    assert read_tree(short_capture) == before
    other = demo_object(tmp_path / "raw")
    generate_capture(other, "clip", 1.0, 8, **synth_cfg)
    assert read_tree(other / "clip")["labels/labels.npz"] != before["labels/labels.npz"]
    assert not list(short_capture.parent.glob(".clip*"))  # no temporary folders left


def test_never_overwrites_a_capture_it_did_not_make(synth_cfg, tmp_path, demo_object):
    obj = demo_object(tmp_path / "raw")
    real = obj / "recorded"
    real.mkdir()
    cv2.imwrite(str(real / "keep.png"), np.zeros((4, 4), np.uint8))
    with pytest.raises(CaptureError, match="recorded.*not made by hoic synth"):
        generate_capture(obj, "recorded", 0.2, 0, **synth_cfg)
    assert (real / "keep.png").is_file() and sorted(p.name for p in real.iterdir()) == ["keep.png"]
    (obj / "empty").mkdir()  # an empty folder (Snakemake makes the output's parent) is fine
    generate_capture(obj, "empty", 0.2, 0, **synth_cfg)
    assert (obj / "empty" / "intrinsics.json").is_file()
    shutil.rmtree(obj / "empty" / "labels")  # a folder that lost its synth.json is no longer ours
    with pytest.raises(CaptureError):
        generate_capture(obj, "empty", 0.2, 0, **synth_cfg)


def test_unknown_object_or_capture(synth_cfg, tmp_path, demo_object):
    obj = demo_object(tmp_path / "raw")
    with pytest.raises(CaptureError, match="not in synth.captures"):
        generate_capture(obj, "nope", None, 0, **synth_cfg)
    other = tmp_path / "raw" / "mug"
    other.mkdir()
    with pytest.raises(CaptureError, match="not a demo object"):
        generate_capture(other, "c", 1.0, 0, **synth_cfg)


def test_take_with_a_grasp_cycle_is_deterministic(synth_cfg, tmp_path):
    """The full driver (start, one grasp cycle with planning, rehearsal and possible rewinds,
    rest) twice from the same seed: identical trajectories and contacts."""
    from hoic.synth.generate import capture_seed, simulate_take
    from hoic.synth.objects import make_mesh
    from hoic.synth.take import REJECT_REASONS

    mesh = make_mesh("box", (39, 61, 106))
    meta = {
        "name": "box",
        "mass": 0.021,
        "color_hints": {"object_rgb": [200, 60, 45], "hand_rgb": [205, 155, 125]},
    }
    build_object_model(mesh, meta, tmp_path / "object", synth_cfg["coacd_threshold"])
    c = synth_cfg["camera"]
    from hoic.synth.generate import camera_intrinsics

    intr = camera_intrinsics(c, 30.0)
    keys = (
        "max_attempts",
        "substeps",
        "max_penetration_mm",
        "view_margin_px",
        "gains",
        "contact",
        "skin",
        "motion",
    )
    runs = []
    for _ in range(2):
        stats = {"attempts": 0, **{f"rejected_{r}": 0 for r in REJECT_REASONS}}
        take, ctx, _, _ = simulate_take(
            tmp_path / "object",
            mesh,
            meta,
            "box",
            intr,
            9.0,
            capture_seed(3, "box", "c"),
            stats,
            **{k: synth_cfg[k] for k in keys},
        )
        runs.append((take.arrays(), [e["name"] for e in ctx.log], stats["attempts"]))
    (a, names, n), (b, names_b, n_b) = runs
    assert "lift" in names and "release" in names and names == names_b and n == n_b
    assert all(np.array_equal(a[k], b[k]) for k in a)
