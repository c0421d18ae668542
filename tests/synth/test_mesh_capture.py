"""A mesh-file object (``synth.objects.<name>: {mesh, mesh_units}``) gets a simulated capture: its
true mesh made by the demo_mesh path (hoic/synth/mesh_input.py), its grasps from its antipodal
pairs (hoic/synth/mesh_grasps.py), checked by the usual IK and rehearsal; and its resting pose."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import trimesh

from hoic.camera import look_at
from hoic.capture import Capture, validate_object
from hoic.geometry import quat_to_mat, rotvec_to_mat
from hoic.synth import mesh_grasps, mesh_input, programs
from hoic.synth.generate import generate_capture, widest_view_yaw
from hoic.synth.grasp_ik import GraspIK
from hoic.synth.grasps import REST_ROTATION
from hoic.synth.objects import make_mesh, write_true_mesh
from hoic.testing import shapes

# a grasp cycle starts only with programs.CYCLE_SECONDS left after the protocol's first second
SECONDS = 8.5
SCALE = 4  # 160 x 120 images: the test is about the simulation, not the rendering


def _small_camera(cfg: dict) -> dict:
    cfg = copy.deepcopy(cfg)
    cam = cfg["camera"]
    cam["width"], cam["height"] = cam["width"] // SCALE, cam["height"] // SCALE
    for k in ("fx", "fy", "cx", "cy"):
        cam[k] = cam[k] / SCALE
    return cfg


def _mesh_object(raw, name: str) -> tuple:
    """raw/<name>/ with the test shape as an STL in millimetres, its true mesh.obj (as rule
    demo_mesh makes it) and object.yaml; returns (folder, synth.objects entry)."""
    entry = shapes.write_mesh_object(raw, name, test_capture="clip", mass=0.05)
    obj = raw / name
    write_true_mesh(obj / "mesh.obj", entry)
    return obj, entry


def test_sphere_mesh_file_is_grasped_and_lifted(tmp_path, synth_cfg):
    name = "sphere"
    obj, entry = _mesh_object(tmp_path, name)
    cfg = _small_camera(synth_cfg)
    cfg["objects"] = {**cfg["objects"], name: entry}
    stats = generate_capture(obj, "clip", SECONDS, 3, **cfg)
    cap = Capture.open(obj / "clip")
    assert validate_object(obj) == []
    assert len(cap) == stats["frames"] == round(SECONDS * 30)
    meta = json.loads((obj / "clip" / "labels" / "synth.json").read_text())
    assert meta["shape"] is None
    grasps = {p["grasp"] for p in meta["program"] if p["name"] == "approach"}
    assert grasps and grasps <= {"mesh_pinch", "mesh_wrap"}
    lab = cap.labels()
    z = lab["object_pose"][:, 2]
    assert np.ptp(z[:30]) < 1e-3  # resting on the table during the protocol's first second
    lifted = np.flatnonzero(z - z[0] > 0.02)
    held = np.intersect1d(lifted, lab["contact_frame"])
    assert len(held) > 5  # lifted off the table while the hand touches it
    # the contacts of those frames push into the object (a grip, not a graze)
    touching = np.isin(lab["contact_frame"], held)
    assert np.linalg.norm(lab["contact_force"][touching], axis=1).max() > 0.1


def test_a_demo_shape_takes_the_planner_when_the_config_says_so(tmp_path, synth_cfg, demo_object):
    obj = demo_object(tmp_path, "box")
    cfg = _small_camera(synth_cfg)
    cfg["motion"] = {**cfg["motion"], "grasps": "planner"}
    generate_capture(obj, "clip", SECONDS, 3, **cfg)
    meta = json.loads((obj / "clip" / "labels" / "synth.json").read_text())
    grasps = {p["grasp"] for p in meta["program"] if p["name"] == "approach"}
    assert meta["shape"] == "box" and grasps and grasps <= {"mesh_pinch", "mesh_wrap"}, grasps
    z = Capture.open(obj / "clip").labels()["object_pose"][:, 2]
    assert (z - z[0]).max() > 0.02  # lifted


def test_rest_rotation_keeps_a_stable_own_orientation_else_the_most_probable():
    cyl, _ = shapes.lying_cylinder()
    cyl.apply_scale(1e-3)
    R = mesh_grasps.rest_rotation(cyl)
    assert (R @ [1.0, 0, 0])[2] == pytest.approx(0, abs=0.05)  # still lying: its axis horizontal
    # tilted by 45 degrees its own orientation is no stable pose: it stands on an end cap, the
    # single most probable pose of a cylinder of this length
    tilted = cyl.copy()
    tilted.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 4, [0, 1, 0]))
    R = mesh_grasps.rest_rotation(tilted)
    axis = R @ trimesh.transformations.rotation_matrix(np.pi / 4, [0, 1, 0])[:3, :3] @ [1.0, 0, 0]
    assert abs(axis[2]) == pytest.approx(1, abs=0.01)
    pose = programs.object_rest_pose(R, np.asarray(tilted.vertices), np.zeros(2), 0.3)
    low = (tilted.vertices @ quat_to_mat(pose[3:]).T + pose[:3])[:, 2].min()
    assert low == pytest.approx(0, abs=1e-9)


def test_a_mug_rests_with_its_handle_across_the_view(synth_cfg):
    """A mesh-file object rests with its widest side to the camera: a mug's handle in profile, not
    hidden behind the cup (where it is never seen, never reconstructed, and the mug's turn about its
    axis is unobservable); seen from the side the handle turns with the view."""
    mug, _ = shapes.mug()
    mug.apply_scale(1e-3)
    R = mesh_grasps.rest_rotation(mug)
    v = np.asarray(mug.vertices)
    handle = np.array([1.0, 0.0, 0.0])  # shapes.mug: the handle is on the cup's +x side
    cam = synth_cfg["camera"]
    eye = look_at(cam["eye"], cam["target"])[:3, 3]
    for to_eye in (eye - [-0.07, 0.0, 0.05], np.array([1.0, 0.0, 0.3])):
        yaw = widest_view_yaw(R, v, to_eye)
        h = rotvec_to_mat(np.array([0.0, 0.0, yaw])) @ R @ handle
        view = to_eye[:2] / np.linalg.norm(to_eye[:2])
        assert abs(h[2]) < 0.05 and abs(h[:2] @ view) < np.sin(np.radians(10)), (to_eye, yaw, h)


def _planned_ik_errors(mesh, R: np.ndarray, kind: str) -> list[float]:
    """The IK error (m) of the planner's ``kind`` grasp of ``mesh`` resting with rotation R, for a
    reach from the left and from the right (inf: no pad pair within the hand's span)."""
    height = -(mesh.vertices @ R.T)[:, 2].min()
    ik = GraspIK(mesh, np.concatenate([R.T @ [0, 0, 1.0], [height]]))
    planner = mesh_grasps.MeshGrasps(mesh, samples=1000)
    rng = np.random.default_rng(0)
    out = []
    for yaw in (-0.3, 0.3):
        fwd = R.T @ np.array([-np.sin(yaw), np.cos(yaw), 0.0])
        g = mesh_grasps.plan_grasp(ik, planner, kind, R, height, fwd, rng)
        out.append(np.inf if g is None else g.error)
    return out


@pytest.mark.parametrize("name", ["mug", "l_block"])
def test_power_grasp_of_a_mug_and_an_l_block_is_within_the_ik_limit(name, synth_cfg):
    # a palm target on the surface above the grip (the mug: the cup's floor seen through its
    # opening; the L-block: the top of its 30 mm bar) left every power IK 46-87 mm off, past the
    # 40 mm at which programs.plan re-plans, so every power cycle was rejected
    mesh, _ = shapes.SHAPES[name]()
    mesh.apply_scale(1e-3)
    mesh = mesh_input.repair(mesh, voxels=48).mesh
    errors = _planned_ik_errors(mesh, mesh_grasps.rest_rotation(mesh), "power")
    assert max(errors) < synth_cfg["motion"]["max_ik_error"], errors


@pytest.mark.parametrize("shape", ["box", "bottle", "banana"])
def test_the_planner_grasps_the_demo_shapes_as_they_rest(shape, synth_cfg):
    """synth.motion.grasps: planner - the demo shapes' grasps from the same antipodal planner as a
    mesh file's, on the shape as it rests in the demo (the banana lying), within the IK limits
    at which programs.plan keeps a grasp (precision: half the power grasp's)."""
    mesh = make_mesh(shape, synth_cfg["objects"][shape]["extents_mm"])
    limit = synth_cfg["motion"]["max_ik_error"]
    for kind, lim in (("power", limit), ("precision", 0.5 * limit)):
        errors = _planned_ik_errors(mesh, REST_ROTATION[shape], kind)
        assert max(errors) < lim, (kind, errors)


def test_grasp_view_across_turns_the_closing_line_away_from_the_camera(synth_cfg):
    """motion.grasp_view: across - the box standing, reached along +y towards a camera at +y: the
    planner's closing lines (thumb to fingers) run across the view instead of along it."""
    mesh = make_mesh("box", synth_cfg["objects"]["box"]["extents_mm"])
    R = REST_ROTATION["box"]
    height = -(mesh.vertices @ R.T)[:, 2].min()
    ik = GraspIK(mesh, np.concatenate([R.T @ [0, 0, 1.0], [height]]))
    planner = mesh_grasps.MeshGrasps(mesh, samples=1000)
    pairs = planner.pairs(R, height)
    fwd = view = np.array([0.0, 1.0, 0.0])
    up = np.array([0.0, 0.0, 1.0])

    def along_view(v) -> float:  # mean |cos| between the closing line and the view, seen from above
        rng = np.random.default_rng(0)
        cos = []
        for kind in ("power", "precision"):
            for _ in range(10):
                f = planner.template(ik, kind, pairs, fwd, up, rng, v).forward
                cos.append(abs(f[:2] @ view[:2]) / np.linalg.norm(f[:2]))
        return float(np.mean(cos))

    assert along_view(None) > 0.9 and along_view(view) < 0.3
