"""Contact-aware references (hoic/heuristic.py): fingers closed onto / opened out of a held
object, a resting object set down and held still, contact forces that explain it."""

from __future__ import annotations

import numpy as np
import pytest

from hoic import geometry, hand, heuristic
from hoic.eval_scene import ContactProbe, MeshSDF
from hoic.sim import demo
from hoic.synth.objects import box


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    xml = demo.demo_object(tmp_path_factory.mktemp("box"))
    return box(demo.BOX_MM), ContactProbe(xml, 0.0, 0.002)


def test_held_object_fingers_end_at_pad_depth_and_reference_presses_deeper(scene):
    mesh, probe = scene
    h, o = demo.demo_motion(60)
    # hand and box lifted 5 cm together: the box is held; the scripted fingers curl into its top
    h[:, 2] += 0.054
    o[:, 2] += 0.05
    kin, sdf = hand.HandKinematics(), MeshSDF(mesh)
    before = heuristic.finger_depth(kin, sdf, h, o)
    assert before[-1, 1] > 0.005  # the middle finger ends 7 mm deep in the kinematic input
    out = heuristic.correct_motion(h, o, 30.0, mesh, probe, table_height=0.0,
                                   cfg={"pad_depth_mm": 0.5, "squeeze_mm": 2.0})
    after = heuristic.finger_depth(kin, sdf, out["hand_pose"], out["object_pose"])
    pressed = heuristic.finger_depth(kin, sdf, out["reference_hand_pose"], out["object_pose"])
    touching = before[:, 1:3] > -0.002  # middle and ring: near or in the top face
    assert touching.sum() > 80
    np.testing.assert_allclose(after[:, 1:3][touching], 0.0005, atol=0.0005)
    np.testing.assert_allclose(pressed[:, 1:3][touching], 0.0025, atol=0.0006)
    assert not out["rest"].any()
    # fingers far from the surface are left as they were (only the smoothing moves them)
    np.testing.assert_allclose(after[:, 4], before[:, 4], atol=0.002)


def test_far_finger_of_a_held_object_closes_onto_it(scene):
    mesh, probe = scene
    kin, sdf = hand.HandKinematics(), MeshSDF(mesh)
    h, o = demo.demo_motion(30)
    h, o = h[:1].repeat(30, 0), o[:1].repeat(30, 0)  # one held pose
    h[:, 2] += 0.05
    o[:, 2] += 0.05
    # raise the hand until the middle finger hovers 5 mm above the top face
    h[:, 2] += 0.005 + heuristic.finger_depth(kin, sdf, h[:1], o[:1])[0, 1]
    before = heuristic.finger_depth(kin, sdf, h, o)
    np.testing.assert_allclose(before[:, 1], -0.005, atol=1e-4)
    out = heuristic.correct_motion(h, o, 30.0, mesh, probe, table_height=0.0)
    after = heuristic.finger_depth(kin, sdf, out["hand_pose"], out["object_pose"])
    np.testing.assert_allclose(after[:, 1], 0.0005, atol=0.0003)
    assert out["closed"][:, 1].all() and (out["curl"][:, 1] > 0).all()
    # a finger farther than close_mm stays where it was
    far = before[:, 4] < -0.011
    assert far.all() and not out["closed"][:, 4].any()


def test_resting_object_is_held_still_on_the_table_and_its_contacts_explain_it(scene):
    mesh, probe = scene
    rng = np.random.default_rng(0)
    h, o = demo.demo_motion(60)
    h[:, 2] += 0.05  # hand well above the box
    o[:, :3] += rng.normal(0.0, 0.0007, (60, 3))  # tracker jitter
    o[:, 2] += 0.002
    out = heuristic.correct_motion(h, o, 30.0, mesh, probe, table_height=0.0)
    assert out["rest"].all()
    np.testing.assert_allclose(out["object_pose"], out["object_pose"][:1].repeat(60, 0), atol=1e-12)
    low = heuristic.lowest_height(out["object_pose"][:1], np.asarray(mesh.vertices))[0]
    assert low == pytest.approx(0.0, abs=1e-9)
    # held still on the table: the table's contacts carry its weight, nothing is left over
    inner = slice(1, -1)
    res = np.linalg.norm(out["residual_force"][inner], axis=1)
    assert res.max() < 1e-3 * probe.mass * 9.81
    raw = heuristic.contact_forces(probe, h, o, 30.0)
    assert np.linalg.norm(raw["residual_force"][inner], axis=1).mean() > 10 * res.mean() + 1e-4
    assert (out["contact_hand_body"] == -1).all() and len(out["contact_frame"]) > 0
    np.testing.assert_allclose(out["net_contact_force"][inner, 2], probe.mass * 9.81, rtol=1e-3)


def test_smoothing_keeps_rotations_through_a_quaternion_sign_flip():
    t = np.linspace(0, 1, 40)
    q = geometry.rotvec_to_quat(np.stack([0 * t, 0 * t, 0.5 * t], 1))
    q[::2] *= -1  # the same rotations, alternating signs
    s = heuristic.smooth_quaternions(q, 1.5)
    ang = geometry.quat_angle_between(s, geometry.rotvec_to_quat(np.stack([0 * t, 0 * t, 0.5 * t], 1)))
    assert ang.max() < 0.02
