"""The kinematic rule's refit of the tracked object poses to the finished object model
(``hoic.tracking.refit``)."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
from clips import BOX_RGB, camera

from hoic import geometry
from hoic.testing import shapes
from hoic.testing.render import SceneRenderer, add_sensor_noise
from hoic.tracking.refit import refit_poses


def _turn(deg: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = geometry.rotvec_to_mat(np.array([0.0, 0.0, np.radians(deg)]))
    return T


def _at_rest(seen, model_mesh, true: np.ndarray) -> dict:
    """Three noisy frames at processing resolution (depth, mask) of mesh ``seen`` at pose ``true``,
    the intrinsics, and ``model_mesh``'s surface points with normals (the refit's model)."""
    import trimesh

    intr = camera()
    r = SceneRenderer(intr, seen, object_rgb=BOX_RGB)
    f = r.render(None, geometry.mat_to_pose(true))
    r.close()
    rng = np.random.default_rng(0)
    frames = [(add_sensor_noise(f.depth, rng)[::2, ::2], f.object[::2, ::2]) for _ in range(3)]
    K = intr.K.copy()
    K[:2] /= 2
    pts, face = trimesh.sample.sample_surface_even(model_mesh, 4000, seed=0)
    model = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    model.normals = o3d.utility.Vector3dVector(model_mesh.face_normals[face])
    return {"frames": frames, "true": true, "K": K, "shape": frames[0][0].shape, "W": intr.world_from_camera,
            "model": model}


@pytest.fixture(scope="module")
def mug_at_rest():
    """A mug resting on the table with its handle seen from the side."""
    mug, _ = shapes.mug()
    mug.apply_scale(1e-3)
    return _at_rest(mug, mug, _turn(-60.0))


def _spin_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(geometry.rot_angle_between(a[:3, :3], b[:3, :3])))


def test_refit_turns_a_lost_spin_back_where_the_handle_is_seen(mug_at_rest):
    """The tracker's pose turned 60 degrees about the mug's axis (its spin lost in the hand; set
    down, the body still fits the depth): the refit finds the true spin, since at the wrong one
    the handle stands where the camera sees the table. ICP alone from the wrong spin does not."""
    m = mug_at_rest
    tracked = np.repeat((m["true"] @ _turn(60.0))[None], 3, axis=0)
    lost = np.zeros(3, bool)
    args = (tracked, lost, m["frames"], m["K"], m["shape"], m["W"], m["model"])
    refit, s = refit_poses(*args, window=1)
    assert s["spin_corrections"] >= 1 and s["refit_frames"] == 3
    for W in refit:
        assert _spin_error_deg(W, m["true"]) < 3.0
        assert np.linalg.norm(W[:3, 3] - m["true"][:3, 3]) < 0.003
    icp_only, _ = refit_poses(*args, window=1, spin_hypotheses=0)
    assert min(_spin_error_deg(W, m["true"]) for W in icp_only) > 30.0


def test_refit_keeps_the_tracker_motion_through_lost_frames(mug_at_rest):
    """A frame the tracker lost keeps the tracker's motion with the last correction: corrected in
    frame 0, still corrected in frame 1 though nothing was fitted there, and the tracker's turn
    between frames 1 and 2 (here none) is kept."""
    m = mug_at_rest
    tracked = np.repeat((m["true"] @ _turn(60.0))[None], 3, axis=0)
    lost = np.array([False, True, True])
    refit, s = refit_poses(tracked, lost, m["frames"], m["K"], m["shape"], m["W"], m["model"], window=1)
    assert s["refit_frames"] == 1
    np.testing.assert_allclose(refit[1], refit[0], atol=1e-12)
    np.testing.assert_allclose(refit[2], refit[0], atol=1e-12)
    assert _spin_error_deg(refit[2], m["true"]) < 3.0


def test_refit_sees_the_handle_it_cannot_explain(mug_at_rest):
    """Turned 180 degrees, the model's handle hides behind the body: the camera sees through
    nothing, and the observed handle lies beyond ICP's reach, so fitness and free space both
    pass the wrong spin. The score's unexplained share (points farther than ``explain_m`` from
    the model) fails it, and the spin search turns it back; without that share it stays."""
    m = mug_at_rest
    tracked = np.repeat((m["true"] @ _turn(180.0))[None], 3, axis=0)
    args = (tracked, np.zeros(3, bool), m["frames"], m["K"], m["shape"], m["W"], m["model"])
    # a clean render scores lower than a real capture's frames; spin_score is lowered to match
    refit, s = refit_poses(*args, window=1, spin_score=0.05)
    assert s["spin_corrections"] >= 1
    assert max(_spin_error_deg(W, m["true"]) for W in refit) < 3.0
    blind, _ = refit_poses(*args, window=1, spin_score=0.05, explain_m=1.0)
    assert min(_spin_error_deg(W, m["true"]) for W in blind) > 90.0


def test_refit_offset_tracker_keeps_the_tracker_placement(mug_at_rest):
    """The tracker's poses are 4 mm off the truth in every frame (its frame alignment, or a
    model whose surface is offset; the captures cannot tell which), and in the last two frames
    also 60 degrees off in spin. ``offset: tracker`` turns the spin back but keeps the 4 mm,
    the constant measured where the two agree on rotation; ``offset: model`` takes the refit's
    own placement, here the truth."""
    m = mug_at_rest
    shift = np.eye(4)
    shift[:3, 3] = [0.004, 0.0, 0.0]
    tracked = np.stack([shift @ m["true"]] * 2 + [shift @ m["true"] @ _turn(60.0)] * 2)
    frames = m["frames"] + m["frames"][:1]
    args = (tracked, np.zeros(4, bool), frames, m["K"], m["shape"], m["W"], m["model"])
    kept, s = refit_poses(*args, window=1)
    assert np.linalg.norm(np.asarray(s["offset_removed_mm"]) - [-4.0, 0.0, 0.0]) < 1.0
    own, _ = refit_poses(*args, window=1, offset="model")
    for Wk, Wo in zip(kept, own, strict=True):
        assert _spin_error_deg(Wk, m["true"]) < 3.0
        assert np.linalg.norm(Wk[:3, 3] - shift[:3, 3] - m["true"][:3, 3]) < 0.001
        assert np.linalg.norm(Wo[:3, 3] - m["true"][:3, 3]) < 0.001


def test_a_turn_that_maps_the_model_onto_itself_is_not_taken():
    """A box model with a bump at one end, the real box's at the other (a model's surface error): the
    spin search finds that half a turn explains the bump. The model matches itself under that turn
    to its accuracy, so the refit keeps the equivalent nearest its start (the tracker's pose),
    instead of a reference whose held box flips half a turn between frames."""
    import trimesh

    from hoic.object.symmetry import symmetry_group

    def bumped(x):
        body = trimesh.creation.box((0.10, 0.06, 0.04))
        bump = trimesh.creation.box((0.03, 0.03, 0.006))
        bump.apply_translation((x, 0.0, 0.023))
        m = trimesh.util.concatenate([body, bump])
        m.apply_translation((0.0, 0.0, 0.02))  # resting on the table, its centre on the world's z axis
        return m

    model_mesh = bumped(0.03)
    m = _at_rest(bumped(-0.03), model_mesh, np.eye(4))
    syms, _ = symmetry_group(model_mesh, tol_mm=1.5, any_rotation=False)
    assert len(syms) >= 2
    tracked = np.repeat(np.eye(4)[None], 3, axis=0)
    args = (tracked, np.zeros(3, bool), m["frames"], m["K"], m["shape"], m["W"], m["model"])
    turned, s = refit_poses(*args, window=1, spin_score=0.0)
    assert s["spin_corrections"] >= 1 and min(_spin_error_deg(W, np.eye(4)) for W in turned) > 170.0
    kept, s = refit_poses(*args, window=1, spin_score=0.0, symmetries=syms)
    assert s["symmetric_turns"] >= 1
    for W in kept:
        assert _spin_error_deg(W, np.eye(4)) < 3.0 and np.linalg.norm(W[:3, 3]) < 0.003
