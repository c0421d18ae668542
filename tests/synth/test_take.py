"""A simulated take: the object is moved only through contact (it is held above its start
height only while the hand touches it), a contact deeper than the rejection threshold rejects the take,
the labelled contact forces balance the object's weight, and the rejection rules fire."""

from __future__ import annotations

import numpy as np
import pytest

from hoic.synth import programs
from hoic.synth.generate import (
    _set_contact,
    build_object_model,
    camera_intrinsics,
    object_rest_pose,
    sample_appearance,
)
from hoic.synth.grasp_ik import GraspIK
from hoic.synth.grasps import REST_ROTATION
from hoic.synth.objects import make_mesh
from hoic.synth.scene import build_scene
from hoic.synth.take import Rejected, Take

META = {
    "name": "box",
    "mass": 0.021,
    "color_hints": {"object_rgb": [200, 60, 45], "hand_rgb": [205, 155, 125]},
}


def _world(tmp_path, cfg, seed=0):
    mesh = make_mesh("box", (39, 61, 106))
    build_object_model(mesh, META, tmp_path / "object", cfg["coacd_threshold"])
    c = cfg["camera"]
    intr = camera_intrinsics(c, cfg["fps"])
    rng = np.random.default_rng(seed)
    sc = build_scene(tmp_path / "object", intr, sample_appearance(rng, META), cfg["gains"], cfg["skin"])
    _set_contact(sc, **cfg["contact"])
    take = Take(
        sc, intr, cfg["fps"], cfg["substeps"], cfg["max_penetration_mm"] * 1e-3, cfg["view_margin_px"]
    )
    take.set_object_vertices(np.asarray(mesh.vertices))
    ctx = programs.Context(
        take,
        GraspIK(mesh, np.array([0, 0, 1.0, 0])),
        "box",
        np.asarray(mesh.extents),
        REST_ROTATION["box"],
        float(sc.model.body_mass[sc.object_body]),
        rng,
        {**cfg["motion"], "finger_kp": cfg["gains"]["finger_kp"]},
    )
    pose = object_rest_pose(REST_ROTATION["box"], np.asarray(mesh.vertices), np.array([-0.05, 0.0]), 0.2)
    return take, ctx, pose


def _lift(take, ctx, pose, fps, max_penetration=None):
    """A power grasp from its stand-off, lift 6 cm, hold still; returns the start COM height.
    ``max_penetration``: the take's rejection threshold from after the grasp was planned."""
    take.reset(programs.start_pose(ctx), pose)
    g, T = programs.plan(ctx, "power")
    far, _ = programs.pre_grasp(ctx, g, T)
    take.reset(far, pose)  # start at the stand-off: the clip stays short
    take.max_penetration = max_penetration or take.max_penetration
    z0 = take.object_com()[2]

    def program():
        yield from programs.approach(ctx, g, T)
        yield from programs.close(ctx, g, T)
        yield from programs.lift(ctx, 0.06)
        yield from programs.hold(ctx, 0.5)

    take.run(program(), int(4 * fps), until_done=True)
    return z0


@pytest.fixture(scope="module")
def lifted(tmp_path_factory, synth_cfg):
    """A short take: a power grasp from its stand-off, lift 6 cm, hold still."""
    take, ctx, pose = _world(tmp_path_factory.mktemp("take"), synth_cfg)
    return take, _lift(take, ctx, pose, synth_cfg["fps"])


def test_object_above_the_table_only_while_touched(lifted):
    take, z0 = lifted
    lab = take.arrays()
    com = np.array([take.m.body_ipos[take.scene.object_body]])
    up = lab["object_pose"][:, 2]  # frame origin = centre of the box = its centre of mass
    raised = np.flatnonzero(up > z0 + 0.01)
    assert len(raised) > 10  # it was lifted
    touched = set(lab["contact_frame"].tolist())
    assert all(int(f) in touched for f in raised)  # ... and held by contact in every frame it is up
    assert np.allclose(com, 0.0, atol=1e-6)


def test_penetration_beyond_threshold_is_rejected(tmp_path, lifted, synth_cfg):
    """The lifted take's grip presses into the object, less than the threshold; the same take with
    the threshold below its deepest contact is rejected for penetration."""
    take, _ = lifted
    deepest = -np.nanmin(np.where(np.isfinite(take.log.min_dist), take.log.min_dist, np.nan))
    assert 0 < deepest < synth_cfg["max_penetration_mm"] * 1e-3
    strict, ctx, pose = _world(tmp_path, synth_cfg)
    with pytest.raises(Rejected) as e:
        _lift(strict, ctx, pose, synth_cfg["fps"], max_penetration=0.5 * deepest)
    assert e.value.reason == "penetration" and "hand-object contact" in str(e.value)


def test_contact_labels_carry_the_weight(lifted):
    """Held still, the labelled hand-object forces (on the object, world frame) balance gravity,
    and every normal points from the hand into the object."""
    take, _ = lifted
    lab = take.arrays()
    last = len(lab["object_pose"]) - 1
    sel = lab["contact_frame"] == last
    force = lab["contact_force"][sel].sum(axis=0)
    m = take.m.body_mass[take.scene.object_body]
    g = -take.m.opt.gravity[2]
    assert force[2] == pytest.approx(m * g, rel=0.1)
    assert np.linalg.norm(force[:2]) < 0.1 * m * g
    centre = lab["object_pose"][last, :3]
    n, p = lab["contact_normal"][sel], lab["contact_pos"][sel]
    assert ((np.einsum("ij,ij->i", n, centre - p)) > 0).all()
    fn = np.einsum("ij,ij->i", lab["contact_force"][sel], n)
    assert (fn > -1e-9).all()  # contacts push the object, never pull


def test_drop_is_rejected(tmp_path, synth_cfg):
    take, ctx, pose = _world(tmp_path, synth_cfg)
    take.reset(programs.start_pose(ctx), pose)
    take.start_holding()  # "held" but nothing touches the object
    with pytest.raises(Rejected) as e:
        take.run(programs.hold(ctx, 1.0), 30)
    assert e.value.reason == "drop"


def test_leaving_the_view_is_rejected(tmp_path, synth_cfg):
    take, ctx, pose = _world(tmp_path, synth_cfg)
    q = programs.start_pose(ctx)
    q[0] = 0.6  # far to the right of the image
    take.reset(q, pose)
    with pytest.raises(Rejected) as e:
        take.run(programs.hold(ctx, 0.2), 3)
    assert e.value.reason == "out_of_view"
