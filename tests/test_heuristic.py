"""Contact-aware references (hoic/refine/heuristic.py): fingers closed onto / opened out of a held
object's collision model, a resting object set down in the nearest pose the table carries and held
still, contact forces that explain it."""

from __future__ import annotations

import numpy as np
import pytest

from hoic import geometry
from hoic.eval.scene import ContactProbe
from hoic.refine import heuristic
from hoic.testing import demo


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    xml = demo.demo_object(tmp_path_factory.mktemp("box"))
    return xml, ContactProbe(xml, 0.0, 0.02)  # wide margin: finger distances out to 2 cm


def test_held_object_fingers_end_at_pad_depth_and_reference_presses_deeper(scene):
    xml, probe = scene
    h, o = demo.demo_motion(60)
    # hand and box lifted 5 cm together: the box is held; the scripted fingers curl into its top
    h[:, 2] += 0.05
    o[:, 2] += 0.05
    before = heuristic.finger_depth(probe, h, o)
    assert before[-1, 1] > 0.001  # the middle finger ends inside the box in the kinematic input
    out = heuristic.correct_motion(
        h, o, 30.0, xml, table_height=0.0, cfg={"pad_depth_mm": 0.2, "squeeze_mm": 2.0}
    )
    after = heuristic.finger_depth(probe, out["hand_pose"], out["object_pose"])
    pressed = heuristic.finger_depth(probe, out["reference_hand_pose"], out["object_pose"])
    touching = before[:, 1:3] > -0.002  # middle and ring: near or in the top face
    assert touching.sum() > 80
    # opened to the pad depth, or as far as opening goes (the proximal phalanges lie on the top)
    assert after[:, 1:3][touching].max() < 0.0015
    assert (after[-10:, 1:3] < before[-10:, 1:3] - 0.005).all()
    # (the reference's openings are held two frames either side: 1.4 mm where one begins)
    np.testing.assert_allclose(pressed[:, 1:3][touching], 0.0022, atol=0.0009)
    assert not out["rest"].any()
    # the held box's path is the input's (smoothed): closing moves fingers, not the object
    np.testing.assert_allclose(out["object_pose"][:, :3], o[:, :3], atol=1e-6)


def _hovering(probe, n: int = 30):
    """One held pose for ``n`` frames: the demo hand and box lifted 5 cm together, the hand raised
    until its middle finger hovers 5 mm above the collision box's top face."""
    h, o = demo.demo_motion(n)
    h, o = h[:1].repeat(n, 0), o[:1].repeat(n, 0)
    h[:, 2] += 0.05
    o[:, 2] += 0.05
    h[:, 2] += 0.005 + heuristic.finger_depth(probe, h[:1], o[:1])[0, 1]
    return h, o


def test_far_finger_of_a_held_object_closes_onto_it(scene):
    xml, probe = scene
    h, o = _hovering(probe)
    before = heuristic.finger_depth(probe, h, o)
    np.testing.assert_allclose(before[:, 1], -0.005, atol=1e-4)
    out = heuristic.correct_motion(h, o, 30.0, xml, table_height=0.0)
    after = heuristic.finger_depth(probe, out["hand_pose"], out["object_pose"])
    np.testing.assert_allclose(after[:, 1], 0.0002, atol=0.0003)
    assert out["closed"][:, 1].all() and (out["curl"][:, 1] > 0).all()
    # a finger farther than close_mm stays where it was
    assert (before[:, 4] < -0.011).all() and not out["closed"][:, 4].any()


def _resting(tilt_rad: float, lift_m: float = 0.002, n: int = 60):
    """The demo box still near the table, tilted about x, with tracker jitter; the hand far above."""
    rng = np.random.default_rng(0)
    h, o = demo.demo_motion(n)
    h[:, 2] += 0.05  # hand well above the box
    o[:, :3] += rng.normal(0.0, 0.0007, (n, 3))
    o[:, 2] += lift_m
    o[:, 3:] = geometry.quat_mul(geometry.rotvec_to_quat(np.array([tilt_rad, 0.0, 0.0])), o[:, 3:])
    return h, o


def _tilt_deg(pose):
    return np.degrees(np.arccos(np.clip(geometry.quat_to_mat(pose[3:])[2, 2], -1.0, 1.0)))


def test_resting_object_is_tilted_only_until_the_table_carries_it_and_held_still(scene):
    xml, probe = scene
    # 2 mm above the table and tilted 4 degrees: one edge would touch the table, which cannot carry
    # the weight without a torque
    h, o = _resting(0.07)
    out = heuristic.correct_motion(h, o, 30.0, xml, table_height=0.0)
    assert out["rest"].all()
    np.testing.assert_allclose(out["object_pose"], out["object_pose"][:1].repeat(60, 0), atol=1e-12)
    # tilted back towards its face far enough to stand (its face within 1 mm of the table under
    # the centre of mass needs < 3 degrees), not all the way flat
    assert 0.3 < _tilt_deg(out["object_pose"][0]) < 3.0
    low = heuristic.lowest_height(out["object_pose"][:1], probe.collision_vertices())[0]
    assert abs(low) < 2e-4
    # held still on the table: its contacts carry the weight, nothing is left over
    inner = slice(1, -1)
    res = np.linalg.norm(out["residual_force"][inner], axis=1) + np.linalg.norm(
        out["residual_torque"][inner], axis=1
    )
    assert res.max() < 1e-3 * probe.mass * 9.81
    raw = heuristic.contact_forces(ContactProbe(xml, 0.0, 0.002), h, o, 30.0)
    assert np.linalg.norm(raw["residual_force"][inner], axis=1).mean() > 10 * res.mean() + 1e-4
    assert (out["contact_hand_body"] == -1).all() and len(out["contact_frame"]) > 0
    np.testing.assert_allclose(out["net_contact_force"][inner, 2], probe.mass * 9.81, rtol=1e-3)


def test_resting_object_that_stands_keeps_its_tracked_rotation(scene):
    xml, _ = scene
    # 0.5 degrees: its face is within 0.5 mm of the table everywhere, it stands as tracked (a
    # simulator settling it would snap it flat onto the reconstructed face)
    h, o = _resting(np.radians(0.5))
    out = heuristic.correct_motion(h, o, 30.0, xml, table_height=0.0)
    assert out["rest"].all()
    mean = heuristic.smooth_quaternions(o[:, 3:], 0.0).mean(axis=0)
    mean /= np.linalg.norm(mean)
    assert np.degrees(geometry.quat_angle_between(out["object_pose"][0, 3:], mean)) < 1e-6


def test_object_leaning_far_from_standing_is_no_rest(scene):
    xml, _ = scene
    # still, its lowest corner on the table, tilted 20 degrees: nothing within rest_max_tilt_deg
    # stands, so the hand must be holding it; the frames keep their tracked (smoothed) poses
    h, o = _resting(np.radians(20.0), lift_m=0.0)
    o[:, 2] -= heuristic.lowest_height(o, ContactProbe(xml, 0.0, 0.0).collision_vertices()).min()
    out = heuristic.correct_motion(h, o, 30.0, xml, table_height=0.0)
    assert not out["rest"].any()
    assert np.degrees(geometry.quat_angle_between(out["object_pose"][:, 3:], o[:, 3:])).max() < 1.0
    loose = heuristic.correct_motion(h, o, 30.0, xml, table_height=0.0, cfg={"rest_max_tilt_deg": 25.0})
    assert loose["rest"].all() and _tilt_deg(loose["object_pose"][0]) < 20.0


def test_smoothing_keeps_rotations_through_a_quaternion_sign_flip():
    t = np.linspace(0, 1, 40)
    true = geometry.rotvec_to_quat(np.stack([0 * t, 0 * t, 0.5 * t], 1))
    q = true.copy()
    q[::2] *= -1  # the same rotations, alternating signs
    s = heuristic.smooth_quaternions(q, 1.5)
    assert geometry.quat_angle_between(s, true).max() < 0.02


def _surface(mesh, noise_mm=0.0):
    rng = np.random.default_rng(0)
    a, b = mesh.sample(3000, seed=0), mesh.sample(3000, seed=1)
    return a + rng.normal(0, 1e-3 * noise_mm, a.shape), b + rng.normal(0, 1e-3 * noise_mm, b.shape)


def test_revolution_axis_of_a_noisy_bottle_and_none_for_prisms():
    import trimesh

    R = geometry.quat_to_mat(np.array([0.9, 0.3, -0.2, 0.25]) / np.linalg.norm([0.9, 0.3, -0.2, 0.25]))
    bottle = trimesh.creation.cylinder(radius=0.033, height=0.13, sections=48)
    bottle.apply_transform(np.r_[np.c_[R, [0.01, 0.02, 0.0]], [[0, 0, 0, 1]]])
    axis = heuristic.revolution_axis(*_surface(bottle, noise_mm=0.5), 1.5e-3)
    assert axis is not None and abs(axis @ R[:, 2]) > 0.999
    square_prism = trimesh.creation.box((0.06, 0.06, 0.12))  # two equal principal moments
    assert heuristic.revolution_axis(*_surface(square_prism), 1.5e-3) is None
    assert heuristic.revolution_axis(*_surface(trimesh.creation.box((0.05, 0.067, 0.11))), 1.5e-3) is None


def test_a_resting_bottle_spinning_about_its_axis_rests():
    """The tracked pose of a symmetric object at rest spins about its axis (nothing in the image shows
    the spin): with the axis that is rest, without it motion; a tilt at the same rate is motion."""
    T, fps = 60, 30.0
    axis = np.array([0.0, 0.0, 1.0])
    verts = np.array([[x, y, z] for x in (-0.03, 0.03) for y in (-0.03, 0.03) for z in (-0.065, 0.065)])

    def poses(rate_axis):
        out = np.zeros((T, 7))
        out[:, 2] = 0.065
        for t in range(T):
            out[t, 3:] = geometry.rotvec_to_quat(np.asarray(rate_axis) * 1.5 * t / fps)
        return out

    args = (verts, np.zeros(3), fps, 0.0, np.ones(T, bool), 0.005, 0.03, 0.3)
    spin = poses(axis)
    assert heuristic.rest_frames(spin, *args, axis=axis)[2:-2].all()
    assert not heuristic.rest_frames(spin, *args)[2:-2].any()
    tilt_args = (verts, np.zeros(3), fps, 0.0, np.ones(T, bool), 1.0, 0.03, 0.3)  # any height: rate decides
    assert not heuristic.rest_frames(poses([1.0, 0.0, 0.0]), *tilt_args, axis=axis)[2:-2].any()


def test_rest_is_the_net_motion_over_a_window_not_the_trackers_jitter():
    """A resting object whose tracked rotation jitters by about 2 degrees per frame (1 rad/s as
    frame-to-frame rates) rests by the net motion over 0.4 s, not by central differences; a slow
    real turn (0.5 rad/s) is motion either way."""
    T, fps = 90, 30.0
    verts = np.array([[x, y, z] for x in (-0.02, 0.02) for y in (-0.03, 0.03) for z in (-0.05, 0.05)])
    rng = np.random.default_rng(2)
    jitter = np.zeros((T, 7))
    jitter[:, 2] = 0.05
    jitter[:, 3:] = geometry.rotvec_to_quat(rng.normal(0.0, np.radians(1.2), (T, 3)))
    turning = jitter.copy()
    turning[:, 3:] = geometry.rotvec_to_quat(np.outer(np.arange(T) / fps * 0.5, [0.0, 0.0, 1.0]))
    args = (verts, np.zeros(3), fps, 0.0, np.ones(T, bool), 0.005, 0.03, 0.3)
    inner = slice(6, -6)
    assert heuristic.rest_frames(jitter, *args, window=6)[inner].mean() > 0.9
    assert heuristic.rest_frames(jitter, *args, window=1)[inner].mean() < 0.3
    assert not heuristic.rest_frames(turning, *args, window=6)[inner].any()


def test_a_rest_run_loses_the_lift_off_at_its_end_but_keeps_its_jitter():
    """A run that the windowed rest test lets reach into the lift-off (the last 8 frames rise 1.5 mm
    a frame) ends where the pose leaves the run's mean by more than the tolerance; the jittering
    frames (0.5 mm, 1 degree) stay; a bottle's spin about its axis is no departure, a tilt is."""
    T = 60
    rng = np.random.default_rng(3)
    pose = np.zeros((T, 7))
    pose[:, :3] = [0.0, 0.0, 0.05] + rng.normal(0.0, 0.0005, (T, 3))
    pose[:, 3:] = geometry.rotvec_to_quat(rng.normal(0.0, np.radians(1.0), (T, 3)) / np.sqrt(3))
    pose[52:, 2] += 0.0015 * np.arange(1, 9)
    rest = np.zeros(T, bool)
    rest[5:] = True
    out = heuristic.trim_rest(pose, rest, 0.002, np.radians(3.0))
    assert not out[:5].any()
    assert out[5:52].all() and not out[54:].any()

    axis = np.array([0.0, 0.0, 1.0])
    spin = np.zeros((T, 7))
    spin[:, 2] = 0.05
    spin[:, 3:] = geometry.rotvec_to_quat(np.outer(np.linspace(0, 2.0, T), axis))
    all_rest = np.ones(T, bool)
    assert heuristic.trim_rest(spin, all_rest, 0.002, np.radians(3.0), axis=axis).all()
    tilt = spin.copy()
    angle = np.r_[np.zeros(50), np.linspace(0.1, 0.4, 10)]
    tilt[:, 3:] = geometry.rotvec_to_quat(np.outer(angle, [1.0, 0, 0]))
    kept = heuristic.trim_rest(tilt, all_rest, 0.002, np.radians(3.0), axis=axis)
    assert kept[:50].all() and not kept[50:].any()


def test_output_pads_stop_at_the_visual_surface_and_the_reference_is_unchanged(scene):
    """surface_depth_mm: a closing finger of the method's own output ends at the visual mesh's
    surface (which lies 1.5 mm outside the demo box's shrunk collision part), still within the
    contact margin; the simulation's reference presses as it did without the visual mesh."""
    import trimesh

    from hoic.eval.scene import MeshSDF

    xml, probe = scene
    mesh = trimesh.load(xml.parent / "mesh.obj", force="mesh")
    h, o = _hovering(probe)  # one held pose, the middle finger 5 mm above
    cfg = {"surface_depth_mm": 0.0}
    plain = heuristic.correct_motion(h, o, 30.0, xml, table_height=0.0, cfg=cfg)
    surf = heuristic.correct_motion(h, o, 30.0, xml, table_height=0.0, cfg=cfg, visual_mesh=mesh)
    np.testing.assert_array_equal(surf["reference_hand_pose"], plain["reference_hand_pose"])
    sdf = MeshSDF(mesh)
    col0, vis0 = heuristic.finger_depth(probe, plain["hand_pose"], plain["object_pose"], sdf)
    col, vis = heuristic.finger_depth(probe, surf["hand_pose"], surf["object_pose"], sdf)
    np.testing.assert_allclose(vis0[:, 1], 0.0017, atol=0.0004)  # at the collision model: in the visual mesh
    np.testing.assert_allclose(vis[:, 1], 0.0, atol=0.0003)  # now at the visual surface
    assert (col[:, 1] > -0.002).all() and surf["closed"][:, 1].all()  # still a contact (2 mm margin)


def test_a_lifted_finger_keeps_its_distal_direction_and_its_tip_moves_less_than_opened_whole():
    """curl < 0 lifts: the MCP opens, the PIP closes as much, so a proximal phalanx comes out of
    the surface while the fingertip stays near where the tracker saw it."""
    from hoic import hand

    kin = hand.HandKinematics()
    h, _ = demo.demo_motion(1)
    base = kin.forward(h)
    for f in range(5):
        amount = np.zeros((1, 5))
        amount[0, f] = -0.1
        lifted = kin.forward(heuristic.curl(h, amount))
        whole = h.copy()
        whole[:, 6 + 4 * f + 1 : 6 + 4 * f + 4] -= 0.1
        whole = kin.forward(hand.clip_to_ranges(whole))
        middle = 2 + 3 * f  # the finger's middle phalanx (bodies: palm, then 3 per finger)
        np.testing.assert_allclose(
            lifted.tip_pos[0, f] - lifted.body_pos[0, middle],
            base.tip_pos[0, f] - base.body_pos[0, middle],
            atol=1e-9,
        )
        moved = np.linalg.norm(lifted.tip_pos[0, f] - base.tip_pos[0, f])
        assert 0.002 < moved < 0.5 * np.linalg.norm(whole.tip_pos[0, f] - base.tip_pos[0, f])


def test_past_the_lift_range_the_finger_opens_whole_and_its_tip_moves_on():
    """Within ``lift_max`` the curl only lifts; past it the rest opens all three joints, so the tip
    keeps moving out (a thumb that lifting as far as allowed leaves deep in the object)."""
    from hoic import hand

    kin = hand.HandKinematics()
    h, _ = demo.demo_motion(1)
    h = h.copy()
    h[:, 6:] = hand.joint_ranges()[6:].mean(axis=1)  # mid-range: no joint clips
    base = kin.forward(h).tip_pos[0]
    for f in range(5):

        def tip(a, lift_max, f=f):
            amount = np.zeros((1, 5))
            amount[0, f] = a
            return kin.forward(heuristic.curl(h, amount, lift_max)).tip_pos[0, f]

        np.testing.assert_allclose(tip(-0.2, 0.3), tip(-0.2, np.inf), atol=1e-12)
        at_limit = np.linalg.norm(tip(-0.3, 0.3) - base[f])
        assert np.linalg.norm(tip(-0.5, 0.3) - base[f]) > at_limit + 0.003


def test_finger_table_depth_is_mujocos_own_penetration_of_the_table(scene):
    """The finger capsules' depth below the table top, against MuJoCo's collision of the same
    capsules with the scene's table (the contacts the simulated hand would feel)."""
    import mujoco

    from hoic import hand
    from hoic.sim import scene as sim_scene

    xml, _ = scene
    h, o = demo.demo_motion(1)
    o[:, 0] += 1.0  # the object out of the way
    low = -heuristic.finger_table_depth(h, 0.0)  # (1, 5) each finger's lowest capsule point
    table = float(low.min()) + 0.008  # the lowest finger 8 mm through the table top
    depth = heuristic.finger_table_depth(h, table)[0]
    m = sim_scene.build_scene(xml, table)
    d = mujoco.MjData(m)
    index = sim_scene.SceneIndex.from_model(m, 30.0)
    d.qpos[: sim_scene.HAND_NQ] = hand.pose_to_qpos(h)[0]
    d.qpos[index.object_qpos : index.object_qpos + 7] = o[0]
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    t_geom = m.geom(sim_scene.TABLE_GEOM).id
    seen = np.full(5, -np.inf)
    for c in d.contact[: d.ncon]:
        g = c.geom[1] if c.geom[0] == t_geom else c.geom[0] if c.geom[1] == t_geom else -1
        b = index.geom_hand_body[g] if g >= 0 else -1
        if b > 0:  # a phalanx (0: the palm)
            seen[(b - 1) // 3] = max(seen[(b - 1) // 3], -c.dist)
    inside = depth > 1e-4
    assert inside.any() and np.isclose(depth.max(), 0.008)
    np.testing.assert_allclose(seen[inside], depth[inside], atol=1e-6)
    assert np.isinf(seen[~inside]).all()  # MuJoCo reports no contact for the fingers above it


def _through_the_table(n: int = 30):
    """The demo hand in the air, its lowest finger 8 mm through a table raised to it; the object
    far away, above the table."""
    h, o = demo.demo_motion(n)
    h, o = h[:1].repeat(n, 0), o[:1].repeat(n, 0)
    table = float((-heuristic.finger_table_depth(h[:1], 0.0)).min()) + 0.008
    o[:, 0] += 1.0
    o[:, 2] = table + 0.3
    return h, o, table


def test_reference_fingers_tracked_through_the_table_open_out_of_it_and_the_output_keeps_them(scene):
    xml, _ = scene
    h, o, table = _through_the_table()
    before = heuristic.finger_table_depth(h, table)
    assert before.max() > 0.007
    out = heuristic.correct_motion(h, o, 30.0, xml, table_height=table, cfg={"reference_table": True})
    ref = heuristic.finger_table_depth(out["reference_hand_pose"], table)
    # out of the table to the reference's pad depth (pad_depth_mm + squeeze_mm, 0.7 mm)
    assert ref.max() < 0.0007 + 0.0002
    # the method's own hand is the tracked one (no object near: nothing closes or opens)
    np.testing.assert_allclose(out["hand_pose"], h, atol=1e-9)
    off = heuristic.correct_motion(h, o, 30.0, xml, table_height=table)  # off by default
    np.testing.assert_allclose(off["reference_hand_pose"], h, atol=1e-9)


def test_a_one_frame_opening_of_the_reference_is_held_over_the_smoothing(scene):
    """A fingertip path that cuts into the object for one frame: smoothed alone, the opening of
    that frame shrinks to a fraction and the reference finger stays deep in; held over the
    smoothing's width first, it comes out to about the opening's target."""
    xml, probe = scene
    h, o = _hovering(probe)  # the middle finger 5 mm above the box's top ...
    # ... and curled 12 mm into it in frame 15 alone
    h[15:16] = heuristic.curl(h[15:16], np.array([[0.0, 0.3, 0.0, 0.0, 0.0]]))
    assert heuristic.finger_depth(probe, h[15:16], o[15:16])[0, 1] > 0.012
    # no closing (close_mm under the gap), no smoothing of the hand: only the opening acts
    cfg = {"squeeze_mm": 0.0, "close_mm": 4.0, "smooth_sigma_frames": 0.0}

    def run(sigmas):
        out = heuristic.correct_motion(
            h, o, 30.0, xml, table_height=0.0, cfg={**cfg, "reference_open_hold_sigmas": sigmas}
        )
        ref = heuristic.finger_depth(probe, out["reference_hand_pose"][15:16], out["object_pose"][15:16])
        return out["hand_pose"], ref[0, 1]

    (h_alone, alone), (h_held, held) = run(0.0), run(1.0)
    assert alone > 0.008
    assert held < 0.0002 + 0.0015 + 0.0012  # the target and its slack, and the smoothing's tail
    np.testing.assert_array_equal(h_held, h_alone)  # the method's own hand: no hold


def test_a_finger_opens_only_past_the_slack_and_then_to_it():
    grid = np.linspace(-0.6, 0.6, 25)
    d0 = np.array([[0.001, 0.003, -0.003]])  # m: 1 mm in, 3 mm in, 3 mm off
    depth_grid = d0[None] + 0.01 * grid[:, None, None]  # 10 mm deeper per rad of curl
    close = np.ones((1, 3), bool)
    strict = heuristic.solve_curl(depth_grid, grid, 0.0002, close)
    slack = heuristic.solve_curl(depth_grid, grid, 0.0002, close, slack=0.0015)
    np.testing.assert_allclose(strict[0], [-0.08, -0.28, 0.32], atol=1e-9)
    np.testing.assert_allclose(slack[0], [0.0, -0.13, 0.32], atol=1e-9)  # 3 mm in opens to 1.7 mm


def test_a_rest_pose_fades_into_the_motion_without_a_step_and_leaves_the_rest_alone():
    T, n = 60, 4
    before = np.zeros((T, 7))
    before[:, 0] = np.linspace(0.0, 0.3, T)  # moving along x at 5 mm a frame
    before[:, 3] = 1.0
    after = before.copy()
    fixed = np.zeros(T, bool)
    fixed[:20] = True
    after[:20, 2] += 0.006  # the rest pose: 6 mm higher and turned 6 degrees
    after[:20, 3:] = geometry.rotvec_to_quat(np.array([0.0, 0.0, np.radians(6.0)]))
    out = heuristic.fade_out(before, after, fixed, np.ones(T, bool), n)
    np.testing.assert_array_equal(out[:20], after[:20])
    np.testing.assert_allclose(out[20 + n :], before[20 + n :], atol=1e-12)
    lift = out[:, 2] - before[:, 2]
    np.testing.assert_allclose(np.diff(lift[19 : 21 + n]), -0.006 / (n + 1), atol=1e-12)  # even, no step
    turn = np.degrees(geometry.quat_angle_between(out[:, 3:], before[:, 3:]))
    np.testing.assert_allclose(np.diff(turn[19 : 21 + n]), -6.0 / (n + 1), atol=1e-6)
    # the same rest with a lost frame right after it: nothing crosses it
    ok2 = np.ones(T, bool)
    ok2[20] = False
    np.testing.assert_array_equal(heuristic.fade_out(before, after, fixed, ok2, n)[20:], before[20:])
