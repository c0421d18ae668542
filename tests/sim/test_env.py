"""Imitation env (hoic/sim/env.py, batch.py, observation.py, vec_env.py): shapes, determinism,
frames, PD target timing, compensation wrench, termination, time-outs, divergence."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from hoic import geometry, hand
from hoic.sim import observation as obs_mod
from hoic.sim.env import ImitationEnv
from hoic.sim.vec_env import HOIGymEnv, HOIVecEnv
from hoic.testing.demo import demo_reference


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    return demo_reference(tmp_path_factory.mktemp("demo"), frames=20, clips=2)


def make(ref, n=4, seed=0, **kw):
    kw.setdefault("num_threads", 2)
    return ImitationEnv(ref, num_envs=n, seed=seed, **kw)


def test_reset_step_shapes_zero_action_no_nan(ref):
    env = make(ref, 4)
    obs = env.observe()
    assert obs.shape == (4, env.obs_dim) == (4, obs_mod.observation_size(5))
    assert obs.dtype == np.float32 and env.num_actions == 32
    for _ in range(5):
        res = env.step(np.zeros((4, 32)))
        obs = env.observe()
        assert np.isfinite(obs).all() and np.isfinite(res.reward).all()
        assert res.reward.shape == res.terminated.shape == res.truncated.shape == (4,)
        assert ((0 <= res.reward) & (res.reward <= 1)).all()
        env.reset(np.flatnonzero(res.terminated | res.truncated))
    # the box rests on the table under the hand: zero action keeps it close to the reference
    assert res.terms["object_position_error"].max() < 0.01
    assert not res.diverged.any()


def test_determinism_with_seed(ref):
    runs = []
    for _ in range(2):
        env = make(ref, 3, seed=7)
        rng = np.random.default_rng(1)
        out = [env.observe()]
        for _ in range(4):
            res = env.step(rng.uniform(-0.3, 0.3, (3, 32)))
            env.reset(np.flatnonzero(res.terminated | res.truncated))
            out += [env.observe(), res.reward]
        runs.append(out)
        env.close()
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)
    # the random start follows the seed
    assert make(ref, 8, seed=7).frame_idx.tolist() != make(ref, 8, seed=8).frame_idx.tolist()


def test_pd_target_is_the_rewarded_frame(ref):
    env = make(ref, 2, pd_lead=False)
    env.reset_to([0, 1], [3, 25])
    env.step(np.zeros((2, 32)))
    # zero action: the PD target is exactly the reference of the frame the reward compares with
    assert env.frame_idx.tolist() == [4, 26]
    for e, f in enumerate([4, 26]):
        ctrl = env.sim.ctrl[e]
        np.testing.assert_allclose(ctrl[:3], ref.hand_pose[f, :3], atol=1e-12)
        np.testing.assert_allclose(ctrl[6:], ref.hand_pose[f, 6:], atol=1e-12)
        np.testing.assert_allclose(
            geometry.rotvec_to_mat(ctrl[3:6]), geometry.rotvec_to_mat(ref.hand_pose[f, 3:6]), atol=1e-9
        )


def test_compensation_wrench_in_root_axes_at_com(ref):
    # the policy's residual alone: the base object controller is tested apart
    env = make(ref, 1, object_controller={"enabled": False})
    env.reset_to([0], [0])
    a = np.zeros((1, 32))
    a[0, 26] = 1.0  # force along the root x axis
    a[0, 31] = -0.5  # torque about the root z axis
    R = env.frame.body_rot[0, 0].copy()
    res = env.step(a)
    x = env.sim.env_data(0).xfrc_applied[env.index.object_body]
    np.testing.assert_array_equal(env.sim.wrench[0], x)
    np.testing.assert_allclose(x[:3], 2.5 * R[:, 0], atol=1e-12)
    np.testing.assert_allclose(x[3:], -0.5 * 0.125 * R[:, 2], atol=1e-12)
    np.testing.assert_allclose(res.wrench[0], x)
    np.testing.assert_allclose(res.terms["compensation_force"], [2.5])
    # actions are clipped to [-1, 1]: 5 and -3 act as 1 and -1 in the root's axes of the new step
    a[0, 26], a[0, 31] = 5.0, -3.0
    R = env.frame.body_rot[0, 0].copy()
    env.step(a)
    x = env.sim.env_data(0).xfrc_applied[env.index.object_body]
    np.testing.assert_allclose(x[:3], 2.5 * R[:, 0], atol=1e-12)
    np.testing.assert_allclose(x[3:], -0.125 * R[:, 2], atol=1e-12)
    # the no-compensation ablation has a 26-D action and never pushes the object
    env2 = make(ref, 1, compensation=False, object_controller={"enabled": False})
    assert env2.num_actions == 26
    env2.step(np.ones((1, 26)))
    assert not env2.sim.env_data(0).xfrc_applied.any()


def test_contact_normals_and_point_velocities(ref):
    env = make(ref, 1)
    env.reset_to([0], [0])
    for _ in range(3):
        env.step(np.zeros((1, 32)))
    fr = env.frame
    valid = fr.contact_valid[0]
    hand_c = valid & ~fr.contact_support[0]
    table_c = valid & fr.contact_support[0]
    assert hand_c.any() and table_c.any()
    # fingers press on the box top: normal from the hand into the object points down;
    # the table pushes up into the box
    assert (fr.contact_normal[0][hand_c][:, 2] < -0.9).all()
    assert (fr.contact_normal[0][table_c][:, 2] > 0.9).all()
    # rigid point velocities agree with MuJoCo's own
    m, d = env.model, env.sim.env_data(0)
    v_other, _ = fr.contact_other_velocity()
    v_obj = fr.object_point_velocity(fr.contact_pos)
    # the flat form the reward uses: object point minus other body, table static
    ks = np.flatnonzero(valid)
    rel, rel_w = fr.contact_relative_velocity(np.zeros(len(ks), int), ks)
    np.testing.assert_allclose(rel, v_obj[0, ks] - v_other[0, ks], atol=1e-12)
    w_hand = np.where(fr.contact_support[0, ks, None], 0.0, fr.body_vel[0, fr.contact_hand_body[0, ks], :3])
    np.testing.assert_allclose(rel_w, fr.object_cvel[0, :3] - w_hand, atol=1e-12)
    for k in np.flatnonzero(hand_c):
        body = env.index.hand_bodies[fr.contact_hand_body[0, k]]
        np.testing.assert_allclose(v_other[0, k], _point_vel(m, d, body, fr.contact_pos[0, k]), atol=1e-9)
        np.testing.assert_allclose(
            v_obj[0, k], _point_vel(m, d, env.index.object_body, fr.contact_pos[0, k]), atol=1e-9
        )


def _point_vel(m, d, body, p):
    res = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, body, res, 0)
    return res[3:] + np.cross(res[:3], p - d.xpos[body])


def test_termination_fires_on_object_rotation(ref):
    env = make(ref, 2, max_qvel=1e9)
    env.reset_to([0, 1], [0, 0])
    qpos = env.ref_qpos[[0, 0]].copy()
    # env 1: the object turned 1.3 rad about the vertical axis in place (position unchanged)
    qpos[1, 30:34] = geometry.quat_mul(geometry.rotvec_to_quat(np.array([0, 0, 1.3])), qpos[1, 30:34])
    env.sim.set_state([0, 1], qpos, env.ref_qvel[[0, 0]])
    res = env.step(np.zeros((2, 32)))
    assert res.terms["object_rotation_error"][1] > 1.0 > res.terms["object_rotation_error"][0]
    assert res.terms["object_position_error"][1] < 0.02
    assert res.terminated.tolist() == [False, True]
    assert not res.truncated.any()
    # refinement mode does not terminate on deviation
    env3 = make(ref, 2, terminate=False)
    env3.sim.set_state([0, 1], qpos, env.ref_qvel[[0, 0]])
    env3.frame_idx[:] = 0
    assert not env3.step(np.zeros((2, 32))).terminated.any()


def test_time_out_vs_failure(ref):
    env = make(ref, 2, max_episode_steps=3)
    env.reset_to([0, 1], [16, 0])  # env 0: 3 frames before its clip ends (clip length 20)
    flags = []
    for _ in range(3):
        res = env.step(np.zeros((2, 32)))
        flags.append((res.truncated.tolist(), res.terminated.tolist()))
    assert flags[0] == ([False, False], [False, False])
    assert flags[2] == ([True, True], [False, False])  # end of clip / max episode length
    assert env.frame_idx[0] == ref.clip_end[16]
    # a failure is terminated, not a time-out, in rsl-rl's extras
    vec = HOIVecEnv(make(ref, 2), steps_per_iteration=4)
    q = vec.env.frame.qpos.copy()
    q[1, 27:30] += [0.3, 0.0, 0.0]  # object 30 cm away from its reference
    vec.env.sim.set_state([0, 1], q, vec.env.frame.qvel.copy())
    _, rew, dones, extras = vec.step(torch.zeros(2, 32))
    assert dones.tolist() == [0, 1] and extras["time_outs"].tolist() == [False, False]


@pytest.mark.parametrize("stepper", ["rollout", "threads"])
def test_divergence_resets_instead_of_crashing(ref, stepper):
    vec = HOIVecEnv(make(ref, 3, stepper=stepper), steps_per_iteration=4)
    fr = vec.env.frame
    qpos, qvel = fr.qpos.copy(), fr.qvel.copy()
    qvel[1, 26:29] = [1e6, 0.0, 0.0]  # a blown-up object velocity
    qvel[2, 0] = np.nan  # and a NaN
    vec.env.sim.set_state([1, 2], qpos[1:], qvel[1:])
    obs, rew, dones, extras = vec.step(torch.zeros(3, 32))
    assert dones.tolist() == [0, 1, 1] and not extras["time_outs"].any()
    assert rew[1] == 0 and rew[2] == 0 and torch.isfinite(rew).all()
    assert torch.isfinite(obs["policy"]).all()
    assert extras["log"]["env/diverged"] == pytest.approx(2 / 3)
    # the envs were reset to reference states and step normally again
    _, rew2, _, extras2 = vec.step(torch.zeros(3, 32))
    assert extras2["log"]["env/diverged"] == 0 and torch.isfinite(rew2).all()


def test_observation_invariant_to_turning_the_scene_about_vertical(tmp_path):
    a = demo_reference(tmp_path / "a", frames=12)
    b = demo_reference(tmp_path / "a", frames=12, yaw=0.9, shift=(0.25, -0.4))
    ea, eb = make(a, 1, num_threads=1), make(b, 1, num_threads=1)
    for f in (0, 4):
        ea.reset_to([0], [f])
        eb.reset_to([0], [f])
        np.testing.assert_allclose(ea.observe(), eb.observe(), atol=1e-5)
    # one step further the simulations agree closely (not bit-exactly: MuJoCo's friction
    # pyramids and the ball joint's rotation-vector actuators are not yaw-equivariant, and the
    # scene's stiff contacts amplify it in the velocities of the fingers on the box)
    ra, rb = ea.step(np.zeros((1, 32))), eb.step(np.zeros((1, 32)))
    np.testing.assert_allclose(ea.observe(), eb.observe(), atol=6e-2)
    assert np.mean(np.abs(ea.observe() - eb.observe()) > 2e-2) < 0.01
    np.testing.assert_allclose(ra.reward, rb.reward, atol=1e-2)
    # the public code's world 6-D root rotation is not invariant (the option exists for comparison)
    wa, wb = make(a, 1, root_rotation="world_6d"), make(b, 1, root_rotation="world_6d")
    wa.reset_to([0], [0])
    wb.reset_to([0], [0])
    assert np.abs(wa.observe() - wb.observe()).max() > 0.1


def test_observation_function_is_exactly_yaw_and_translation_invariant():
    rng = np.random.default_rng(0)
    E, N = 3, 5
    R = lambda *s: geometry.rotvec_to_mat(rng.normal(size=s + (3,)))  # noqa: E731
    v = lambda *s: rng.normal(size=s + (3,))  # noqa: E731
    args = dict(
        root_pos=v(E),
        root_rot=R(E),
        finger_q=rng.normal(size=(E, 20)),
        finger_qd=rng.normal(size=(E, 20)),
        root_linvel=v(E),
        root_angvel=v(E),
        points=v(E, 20),
        object_pos=v(E),
        object_rot=R(E),
        object_linvel=v(E),
        object_angvel=v(E),
        ref_finger_q=rng.normal(size=(E, N, 20)),
        ref_root_pos=v(E, N),
        ref_root_rot=R(E, N),
        ref_points=v(E, N, 20),
        ref_object_pos=v(E, N),
        ref_object_rot=R(E, N),
    )
    G = geometry.rotvec_to_mat(np.array([0.0, 0.0, 2.1]))
    t = np.array([0.4, -1.0, 0.0])
    moved = dict(args)
    for k in ("root_pos", "points", "object_pos", "ref_root_pos", "ref_points", "ref_object_pos"):
        moved[k] = args[k] @ G.T + t
    for k in ("root_linvel", "root_angvel", "object_linvel", "object_angvel"):
        moved[k] = args[k] @ G.T
    for k in ("root_rot", "object_rot", "ref_root_rot", "ref_object_rot"):
        moved[k] = G @ args[k]
    np.testing.assert_allclose(obs_mod.observation(**args), obs_mod.observation(**moved), atol=1e-5)
    # a tilt (not about the vertical) changes the gravity part only
    T = geometry.rotvec_to_mat(np.array([0.5, 0.0, 0.0]))
    tilted = dict(
        args, **{k: T @ args[k] for k in ("root_rot", "object_rot", "ref_root_rot", "ref_object_rot")}
    )
    for k in (
        "root_pos",
        "points",
        "object_pos",
        "ref_root_pos",
        "ref_points",
        "ref_object_pos",
        "root_linvel",
        "root_angvel",
        "object_linvel",
        "object_angvel",
    ):
        tilted[k] = args[k] @ T.T
    d = np.abs(obs_mod.observation(**args) - obs_mod.observation(**tilted))[0]
    assert d[:3].max() > 0.1 and d[3:].max() < 1e-5


def test_future_frames_and_observation_content(ref):
    env = make(ref, 1, future_frames=3)
    assert env.obs_dim == obs_mod.observation_size(3)
    env.reset_to([0], [17])
    np.testing.assert_array_equal(env.future_index(env.frame_idx), [[18, 19, 19]])  # held at the clip end
    obs = env.observe()[0]
    # gravity in the root frame (the hand lies palm down: root z up, gravity along -z)
    np.testing.assert_allclose(obs[:3], [0, 0, -1], atol=1e-6)
    np.testing.assert_allclose(obs[3:23], ref.hand_pose[17, 6:], atol=1e-6)


def test_vec_env_contract_and_curriculum_iteration(ref):
    vec = HOIVecEnv(make(ref, 4), steps_per_iteration=2, first_iteration=10)
    obs = vec.get_observations()
    assert list(obs.keys()) == ["policy"] and obs["policy"].shape == (4, vec.env.obs_dim)
    assert vec.num_envs == 4 and vec.num_actions == 32 and vec.max_episode_length == 300
    _, rew, dones, extras = vec.step(torch.zeros(4, 32))
    assert rew.shape == dones.shape == extras["time_outs"].shape == (4,)
    for k in ("reward/reward", "reward/phys", "reward/pose", "env/residual_force", "env/terminated"):
        assert k in extras["log"]
    vec.step(torch.zeros(4, 32))
    vec.step(torch.zeros(4, 32))
    assert vec.env.rewards.iteration == 11


def test_gym_env(ref):
    from gymnasium.utils.env_checker import check_env

    env = HOIGymEnv(make(ref, 1, num_threads=1))
    obs, info = env.reset(seed=3, options={"frame": 2})
    assert info["frame"] == 2 and obs.shape == env.observation_space.shape
    obs, r, term, trunc, info = env.step(np.zeros(32, np.float32))
    assert info["frame"] == 3 and 0 <= r <= 1
    check_env(env, skip_render_check=True)


def test_rollout_and_thread_steppers_agree(ref):
    rng = np.random.default_rng(5)
    a = rng.uniform(-0.3, 0.3, (3, 32))
    envs = [make(ref, 3, stepper=s) for s in ("rollout", "threads")]
    for env in envs:
        env.reset_to([0, 1, 2], [0, 7, 30])
        env.step(a)
    # from a fresh state (no solver warm start yet) the two compute the same substeps
    np.testing.assert_array_equal(envs[0].frame.qpos, envs[1].frame.qpos)
    np.testing.assert_array_equal(envs[0].frame.contact_pos, envs[1].frame.contact_pos)
    np.testing.assert_array_equal(envs[0].observe(), envs[1].observe())
    # the compensation wrench reaches the object in both (control vector layout of rollout)
    a[:, 26:] = 1.0
    for env in envs:
        env.reset_to([0, 1, 2], [0, 7, 30])
        env.step(a)
    np.testing.assert_array_equal(envs[0].frame.qvel, envs[1].frame.qvel)
    np.testing.assert_array_equal(envs[0].sim.physics_state(), envs[1].sim.physics_state())
    spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
    d = envs[1].sim.env_data(2)
    c = np.empty(mujoco.mj_stateSize(envs[1].model, spec))
    mujoco.mj_getState(envs[1].model, d, c, spec)
    np.testing.assert_array_equal(envs[0].sim.control_vector()[2], c)
    # both say alike what each substep applied (a replay of the step): targets ramped from the last
    # step's to the new ones
    for env in envs:
        env.step(-a)
    seq = [env.sim.control_sequence() for env in envs]
    np.testing.assert_array_equal(seq[0], seq[1])
    np.testing.assert_allclose(seq[0][:, -1], envs[0].sim.control_vector(), atol=1e-12)
    assert np.abs(seq[0][:, 0] - seq[0][:, -1]).max() > 1e-3


@pytest.mark.parametrize("stepper", ["rollout", "threads"])
def test_readout_sensors_are_mujocos_own_state(ref, stepper):
    """What the step returns (decoded from the read-out sensors; rollout: of its extra read-out
    substep) is MuJoCo's own kinematics and contacts of the returned qpos / qvel."""
    env = make(ref, 2, stepper=stepper)
    env.reset_to([0, 1], [0, 9])
    rng = np.random.default_rng(3)
    seen_contacts = 0
    for _ in range(4):
        env.step(rng.uniform(-0.2, 0.2, (2, 32)))
        fr, idx = env.frame, env.index
        for e in range(2):
            d = env.sim.env_data(e)  # mj_step1 at the returned state
            np.testing.assert_array_equal(d.qpos, fr.qpos[e])
            np.testing.assert_allclose(fr.body_pos[e], d.xpos[idx.hand_bodies], atol=1e-12)
            np.testing.assert_allclose(fr.body_rot[e], d.xmat[idx.hand_bodies].reshape(-1, 3, 3), atol=1e-12)
            np.testing.assert_allclose(fr.tip_pos[e], d.site_xpos[idx.tip_sites], atol=1e-12)
            np.testing.assert_allclose(fr.object_pos[e], d.xpos[idx.object_body], atol=1e-12)
            np.testing.assert_allclose(fr.object_rot[e], d.xmat[idx.object_body].reshape(3, 3), atol=1e-12)
            np.testing.assert_allclose(fr.object_com[e], d.xipos[idx.object_body], atol=1e-12)
            # the object's contacts in MuJoCo's list: the same points and depths
            cls = idx.geom_class
            own = sorted(
                (round(c.dist, 12), *np.round(c.pos, 12))
                for c in d.contact[: d.ncon]
                if (cls[c.geom[0]] == 2) != (cls[c.geom[1]] == 2)
            )
            v = fr.contact_valid[e]
            pairs = zip(fr.contact_dist[e][v], fr.contact_pos[e][v], strict=True)
            got = sorted((round(dd, 12), *np.round(p, 12)) for dd, p in pairs)
            assert got == own
            seen_contacts += len(own)
    assert seen_contacts > 0  # the clip's grasp and the table: contacts were compared


def test_a_random_start_reads_the_sensor_data_of_its_reference_frame_read_at_the_first_reset(ref):
    """Random starts take the reference states' sensor data from one read-out of every reference
    frame at the first reset: envs put on any frame later run no read-out step, and read exactly
    what a read-out step of that state gives; their own steps go on from there."""
    env, fresh = make(ref, 3), make(ref, 3)
    env.reset_to([0, 1, 2], [4, 9, 15])
    env.step(np.zeros((3, 32)))
    reads = []
    sense = env.sim.sense
    env.sim.sense = lambda q, v: reads.append(len(q)) or sense(q, v)
    env.reset_to([2, 0], [11, 3])
    assert reads == []
    fresh.sim.set_state([2, 0], env.ref_qpos[[11, 3]], env.ref_qvel[[11, 3]])  # a read-out step
    for e in (0, 2):
        for name in ("qpos", "qvel", "body_pos", "body_rot", "body_vel", "object_cvel", "contact_pos",
                     "contact_valid", "contact_hand_body"):  # fmt: skip
            np.testing.assert_array_equal(getattr(env.frame, name)[e], getattr(fresh.frame, name)[e], err_msg=name)
    # env 1 was not reset: it keeps its stepped state
    assert not np.array_equal(env.frame.qpos[1], env.ref_qpos[9])


def test_steppers_agree_on_interpolated_targets(ref):
    """With pd_interpolate the second step ramps from the first step's targets to its own, in both
    steppers alike; the first step after a reset holds its targets (nothing to ramp from)."""
    rng = np.random.default_rng(6)
    a1, a2 = rng.uniform(-0.3, 0.3, (2, 3, 32))
    runs = {}
    for s, interp in (("rollout", True), ("threads", True), ("rollout", False)):
        env = make(ref, 3, stepper=s, pd_interpolate=interp)
        env.reset_to([0, 1, 2], [0, 7, 30])
        env.step(a1)
        first = env.frame.qpos.copy()
        env.step(a2)
        runs[s, interp] = first, env.frame.qpos.copy()
        env.close()
    np.testing.assert_array_equal(runs["rollout", True][0], runs["rollout", False][0])  # held after reset
    np.testing.assert_allclose(runs["rollout", True][1], runs["threads", True][1], atol=1e-9)
    assert np.abs(runs["rollout", True][1] - runs["rollout", False][1]).max() > 1e-4  # the ramp acts


def test_set_reference_keeps_the_simulation(ref, tmp_path):
    env = make(ref, 1)
    env.reset_to([0], [5])
    q = env.frame.qpos.copy()
    shorter = demo_reference(tmp_path, frames=12)
    shorter.object_xml = ref.object_xml
    env.set_reference(shorter)
    np.testing.assert_array_equal(env.frame.qpos, q)
    assert env.ref.num_frames == 12 and env.ref_points.shape[0] == 12
    other = demo_reference(tmp_path, frames=12)
    other.table_height = None
    with pytest.raises(ValueError, match="another object model"):
        env.set_reference(other)


def test_contact_normal_into_the_object_whichever_geom_comes_first(tmp_path):
    # a sphere object (geom type below the capsule's): MuJoCo lists the object as geom1
    xml = tmp_path / "ball.xml"
    xml.write_text(
        '<mujoco><worldbody><body name="object"><freejoint name="object_root"/>'
        '<inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>'
        '<geom type="sphere" size="0.03" contype="1" conaffinity="1"/></body></worldbody></mujoco>'
    )
    from hoic.sim.batch import BatchSim
    from hoic.sim.scene import SceneIndex, build_scene

    m = build_scene(xml, 0.0)
    sim = BatchSim(m, SceneIndex.from_model(m, 30.0), 1, num_threads=1)
    pose = np.zeros(26)
    pose[:3] = [0.0, -0.075, 0.0675]  # middle / ring proximal capsules (r 10 mm) touch the ball
    qpos = np.r_[hand.pose_to_qpos(pose), [0.0, 0.0, 0.03, 1.0, 0.0, 0.0, 0.0]]
    sim.set_state([0], qpos[None], np.zeros((1, 32)))
    d = sim.env_data(0)
    fr = sim.frame
    hand_c = fr.contact_valid[0] & ~fr.contact_support[0]
    assert hand_c.any()
    obj_geoms = np.flatnonzero(sim.index.geom_class == 2)
    assert any(g[0] in obj_geoms for g in d.contact.geom)  # the reversed order really occurs
    assert (fr.contact_normal[0][hand_c][:, 2] < -0.9).all()
    table_c = fr.contact_valid[0] & fr.contact_support[0]
    assert (fr.contact_normal[0][table_c][:, 2] > 0.9).all()


def _lifted_reference(tmp_path, frames=90, fps=30.0):
    """The demo box flying a sine path 10 cm above the table, the hand 30 cm away (no contact)."""
    from hoic.learn.dataset import Reference
    from hoic.testing.demo import demo_object

    t = np.arange(frames) / fps
    hp = np.zeros((frames, 26))
    hp[:, :3] = [0.3, 0.0, 0.3]
    op = np.zeros((frames, 7))
    op[:, 3] = 1.0
    op[:, 0] = 0.03 * np.sin(2 * np.pi * 0.5 * t)
    op[:, 2] = 0.1 + 0.04 * np.sin(2 * np.pi * 0.8 * t)
    return Reference.from_motion(hp, op, fps, str(demo_object(tmp_path)), 0.0), op


def test_base_object_controller_holds_an_untouched_object_and_its_wrench_is_reported(tmp_path):
    ref, op = _lifted_reference(tmp_path)
    errs = {}
    for enabled in (True, False):
        env = make(ref, 1, terminate=False, object_controller={"enabled": enabled, "floor": 1.0})
        env.reset_to([0], [0])
        err = []
        for _ in range(ref.num_frames - 1):
            res = env.step(np.zeros((1, 32)))
            err.append(res.terms["object_position_error"][0])
        errs[enabled] = np.array(err)
        if enabled:
            # nothing touches the box: all of its support is the base wrench, reported as such
            assert res.terms["num_contacts"][0] == 0
            assert res.wrench[0, 2] > 0.5 * env.index.mass * 9.81
            # the contact model does not count it as explained: the residual is the box's weight
            assert res.residual[0, 2] == pytest.approx(env.index.mass * 9.81, rel=0.3)
        env.close()
    assert errs[True].max() < 0.01  # follows the flying reference within 1 cm
    assert errs[False][-1] > 0.05  # without it the box falls to the table


def test_base_object_controller_schedule_decays_to_the_floor_used_after_training(tmp_path):
    ref, _ = _lifted_reference(tmp_path, frames=10)
    env = make(ref, 2, object_controller={"start": 1.0, "floor": 0.2, "decay_fraction": 0.5})
    vec = HOIVecEnv(env, steps_per_iteration=1, total_iterations=10)
    scales = []
    for _ in range(10):
        vec.step(torch.zeros((2, 32)))
        scales.append(env.controller_scale())
    assert scales[0] == pytest.approx(1.0)
    assert all(a >= b for a, b in zip(scales, scales[1:], strict=False))
    assert scales[5:] == pytest.approx([0.2] * 5)
    env.progress = None  # refinement: the floor
    assert env.controller_scale() == pytest.approx(0.2)
    env.controller["enabled"] = False
    assert env.controller_scale() == 0.0


def test_pd_lead_removes_the_servo_lag_of_a_moving_reference(tmp_path):
    """A hand sweeping through free space at 0.3 m/s while curling its fingers: without the lead
    a finger servo trails by kv / kp x its speed (0.1 s of motion at hand.xml's 1 / 0.1); with it
    the zero action keeps up. The stiff root (500 / 15.8: 0.03 s) follows within the 1 cm its
    piecewise-constant target moves per frame either way, and close to exactly once the target is
    ramped over the substeps (pd_interpolate)."""
    from hoic.learn.dataset import Reference
    from hoic.testing.demo import demo_object

    T, fps = 45, 30.0
    t = np.arange(T) / fps
    hp = np.zeros((T, 26))
    hp[:, :3] = np.stack([0.3 * t - 0.2, 0 * t, 0.3 + 0 * t], 1)
    hp[:, 6 + 1 :: 4] = np.minimum(1.5 * t, 1.2)[:, None]  # MCP flexion of every finger
    op = np.tile([0.3, 0.3, 0.05, 1.0, 0.0, 0.0, 0.0], (T, 1))
    ref = Reference.from_motion(hp, op, fps, str(demo_object(tmp_path)), 0.0)
    err = {}
    for lead in (False, True):
        env = make(ref, 1, terminate=False, pd_lead=lead, pd_interpolate=False)
        env.reset_to([0], [0])
        e = []
        for _ in range(30):
            env.step(np.zeros((1, 32)))
            f = env.frame_idx[0]
            e.append(
                (
                    np.linalg.norm(env.hand_pose()[0, :3] - hp[f, :3]),
                    np.abs(env.hand_pose()[0, 7::4] - hp[f, 7::4]).mean(),
                )
            )
        err[lead] = np.array(e)[10:].mean(axis=0)  # after the start-up transient
        env.close()
    assert err[True][0] < 0.006 and err[False][0] < 0.01
    assert err[False][1] > 0.05 and err[True][1] < 0.5 * err[False][1]
    # targets ramped over the substeps instead of held: the stiff root follows the reference itself
    env = make(ref, 1, terminate=False, pd_lead=True, pd_interpolate=True)
    env.reset_to([0], [0])
    e = []
    for _ in range(30):
        env.step(np.zeros((1, 32)))
        e.append(np.linalg.norm(env.hand_pose()[0, :3] - hp[env.frame_idx[0], :3]))
    env.close()
    assert np.mean(e[10:]) < 0.3 * err[True][0]
