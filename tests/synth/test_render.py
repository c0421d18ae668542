"""The synthetic camera: MuJoCo renders the pinhole model of intrinsics.json, its depth is
z-depth (checked against mj_ray), the physical hand is invisible and the skin adds no mass."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hoic import camera
from hoic.hand import load_hand_model, pose_to_qpos
from hoic.synth import scene
from hoic.synth.generate import build_object_model, camera_intrinsics
from hoic.synth.objects import make_mesh
from hoic.synth.render import CameraRenderer, object_visible_fraction

APP = scene.Appearance(
    (0.8, 0.6, 0.5), (0.8, 0.2, 0.2), (0.1, 0.1, 0.1), (0.6, 0.5, 0.3), (0.7, 0.7, 0.7), (0.2, -0.4, -1.0), 0
)


@pytest.fixture(scope="module")
def world(tmp_path_factory, synth_cfg):
    mesh = make_mesh("box", (39, 61, 106))
    out = tmp_path_factory.mktemp("obj") / "object"
    build_object_model(mesh, {"name": "box", "mass": 0.021}, out, synth_cfg["coacd_threshold"])
    c = synth_cfg["camera"]
    intr = camera_intrinsics(c, 30.0)
    sc = scene.build_scene(out, intr, APP, synth_cfg["gains"], synth_cfg["skin"])
    d = mujoco.MjData(sc.model)
    q = np.zeros(26)
    q[:3] = [0.12, -0.02, 0.09]
    q[3:6] = [np.pi / 2, 0, 0]  # palm to the camera, fingers up
    d.qpos[:27] = pose_to_qpos(q)
    d.qpos[sc.object_qpos] = [-0.05, 0.0, 0.053, 1, 0, 0, 0]
    mujoco.mj_forward(sc.model, d)
    with CameraRenderer(sc, intr.width, intr.height) as cam:
        frame = cam.render(d)
    return sc, d, intr, frame


def test_look_at_puts_the_target_on_the_principal_point(synth_cfg):
    c = synth_cfg["camera"]
    intr = camera_intrinsics({**c, "fx": 600.0, "fy": 600.0, "cx": 300.0, "cy": 250.0}, 30.0)
    R = intr.world_from_camera[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(camera.project(np.array(c["target"]), intr), [300.0, 250.0])
    assert R[:, 1] @ [0, 0, 1] < 0  # image y points down in the world


def test_depth_is_z_depth_equal_to_mj_ray(world):
    sc, d, intr, frame = world
    u, v = np.meshgrid(np.arange(8, 640, 23), np.arange(8, 480, 19))
    uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)
    origin, dirs = camera.pixel_rays(uv, intr)
    axis = intr.world_from_camera[:3, 2]
    groups = np.zeros(6, np.uint8)
    groups[list(scene.RENDER_GROUPS)] = 1
    gid = np.zeros(1, np.int32)
    ray_z, ray_len, rendered = [], [], []
    for (pu, pv), dvec in zip(uv.astype(int), dirs, strict=True):
        dist = mujoco.mj_ray(sc.model, d, origin, dvec, groups, 1, -1, gid)
        patch = frame.depth[pv - 1 : pv + 2, pu - 1 : pu + 2]
        if dist < 0 or patch.max() - patch.min() > 0.005:  # no hit, or a depth edge
            continue
        ray_z.append(dist * float(dvec @ axis))
        ray_len.append(dist)
        rendered.append(frame.depth[pv, pu])
    ray_z, ray_len, rendered = np.array(ray_z), np.array(ray_len), np.array(rendered)
    assert len(ray_z) > 500
    assert np.abs(rendered - ray_z).max() < 1e-3  # z-depth, not ray length (up to 4 cm apart at the corners)
    assert np.abs(rendered - ray_len).max() > 0.02  # ... and the check can tell the two apart


def test_camera_intrinsics_in_the_render(world):
    """A geom's rendered pixels are where the pinhole model of intrinsics.json projects it."""
    sc, d, intr, frame = world
    mask = frame.geom == sc.object_visual
    ys, xs = np.nonzero(mask)
    m = sc.model
    # the box's corners, projected, bound its rendered mask to within a pixel
    corners = np.array(
        [[x, y, z] for x in (-0.0195, 0.0195) for y in (-0.0305, 0.0305) for z in (-0.053, 0.053)]
    )
    R = d.xmat[sc.object_body].reshape(3, 3)
    uv = camera.project(corners @ R.T + d.xpos[sc.object_body], intr)
    assert abs(xs.min() - uv[:, 0].min()) < 1.0 and abs(xs.max() - uv[:, 0].max()) < 1.0
    assert abs(ys.min() - uv[:, 1].min()) < 1.0 and abs(ys.max() - uv[:, 1].max()) < 1.0
    assert m.cam_resolution[sc.camera].tolist() == [intr.width, intr.height]


def test_physical_hand_hidden_skin_massless_and_collision_free(world):
    sc, d, intr, frame = world
    m = sc.model
    seen = set(np.unique(frame.geom).tolist()) - {-1}
    assert not seen & set(sc.hand_geoms.tolist())  # the tracking model's capsules are never rendered
    assert seen & set(sc.skin_geoms.tolist())  # the skin is
    assert (m.geom_contype[sc.skin_geoms] == 0).all() and (m.geom_conaffinity[sc.skin_geoms] == 0).all()
    hand = load_hand_model()
    for b in range(1, hand.nbody):
        name = hand.body(b).name
        assert m.body_mass[m.body(name).id] == pytest.approx(hand.body_mass[b])
        assert np.allclose(m.body_inertia[m.body(name).id], hand.body_inertia[b])


def test_visible_fraction_is_the_share_of_the_object_the_hand_leaves_in_view(world, synth_cfg):
    sc, d, intr, frame = world
    groups = sc.model.geom_group.copy()
    assert object_visible_fraction(sc, d) > 0.97  # the hand beside the box, not in front of it
    # the open hand, palm to the camera, 8 cm in front of the box towards the camera and 4 cm
    # to the side: it covers part of the box
    eye = np.array(synth_cfg["camera"]["eye"])
    box = d.qpos[sc.object_qpos][:3].copy()
    q = np.zeros(26)
    q[:3] = box + 0.08 * (eye - box) / np.linalg.norm(eye - box) + [0.04, 0, -0.03]
    q[3:6] = [np.pi / 2, 0, 0]
    front = mujoco.MjData(sc.model)
    front.qpos[:] = d.qpos
    front.qpos[:27] = pose_to_qpos(q)
    mujoco.mj_forward(sc.model, front)
    hidden = object_visible_fraction(sc, front)
    with CameraRenderer(sc, intr.width, intr.height) as cam:
        seen = (cam.render(front).geom == sc.object_visual).sum() / (frame.geom == sc.object_visual).sum()
    assert 0.1 < hidden < 0.6 and hidden == pytest.approx(seen, abs=0.03), (hidden, seen)
    assert np.array_equal(sc.model.geom_group, groups)  # the object-alone pass leaves the model as it was
