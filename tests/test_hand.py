"""The hand model: MJCF facts, forward kinematics vs MuJoCo, joint ranges honoured in simulation."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hoic import geometry, hand


@pytest.fixture(scope="module")
def model():
    return hand.load_hand_model()


def random_pose(rng, n):
    r = hand.joint_ranges()
    pose = np.zeros((n, 26))
    pose[:, :3] = rng.uniform(-0.5, 0.5, (n, 3))
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    pose[:, 3:6] = axis * rng.uniform(0, hand.ROOT_ROT_LIMIT, (n, 1))
    pose[:, 6:] = rng.uniform(r[6:, 0], r[6:, 1], (n, 20))
    return pose


def test_model_has_26_dof_and_paper_facts(model):
    assert model.nv == 26 and model.nu == 26 and model.nq == 27
    assert [model.actuator(i).name for i in range(model.nu)] == list(hand.DOF_NAMES)
    assert model.opt.timestep == pytest.approx(1 / 450)
    palm = model.body("palm").id
    assert model.body_mass[palm] == pytest.approx(0.3)
    finger_masses = model.body_mass[palm + 1 :]
    assert np.all((finger_masses >= 0.010) & (finger_masses <= 0.016))
    # capsule radius / half-length of the index proximal phalanx (the authors' public implementation)
    g = model.geom("index_proximal")
    assert g.size[0] == pytest.approx(0.010) and g.size[1] == pytest.approx(0.0228)
    # friction 1.0 and condim 3 on every hand geom
    assert np.allclose(model.geom_friction[:, 0], 1.0) and np.all(model.geom_condim == 3)
    # gains: root slides 500/15.8, wrist 20/1 (10x and 4x the public model's 50/5 and 5/0.5 at its
    # damping ratios), fingers 1/0.1 (kv is gainprm-free: biasprm[2] = -kv)
    for a, (kp, kp_public, kv_public) in {0: (500, 50, 5), 3: (20, 5, 0.5)}.items():
        kv = -model.actuator_biasprm[a, 2]
        assert model.actuator_gainprm[a, 0] == kp and kv / kp**0.5 == pytest.approx(kv_public / kp_public**0.5, rel=0.01)
    assert model.actuator_gainprm[10, 0] == 1 and model.actuator_biasprm[10, 2] == pytest.approx(-0.1)


def test_fk_matches_mujoco(model):
    rng = np.random.default_rng(0)
    kin = hand.HandKinematics(model)
    data = mujoco.MjData(model)
    poses = random_pose(rng, 50)
    fk = kin.forward(poses)  # batched
    for k, pose in enumerate(poses):
        data.qpos[:] = hand.pose_to_qpos(pose)
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(fk.body_pos[k], data.xpos[kin.body_ids], atol=1e-9)
        np.testing.assert_allclose(fk.body_rot[k], data.xmat[kin.body_ids].reshape(-1, 3, 3), atol=1e-9)
        tips = np.stack([data.site(s).xpos for s in hand.FINGERTIP_SITES])
        np.testing.assert_allclose(fk.tip_pos[k], tips, atol=1e-9)


def test_capsules_world_match_mujoco_geoms(model):
    kin = hand.HandKinematics(model)
    data = mujoco.MjData(model)
    pose = random_pose(np.random.default_rng(1), 1)[0]
    data.qpos[:] = hand.pose_to_qpos(pose)
    mujoco.mj_kinematics(model, data)
    a, b, r = kin.capsules_world(kin.forward(pose))
    caps = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE]
    centres = (a + b) / 2
    np.testing.assert_allclose(centres, data.geom_xpos[caps], atol=1e-9)
    np.testing.assert_allclose(r, model.geom_size[caps, 0])


def test_pose_qpos_round_trip_and_no_gimbal_lock():
    rng = np.random.default_rng(2)
    poses = random_pose(rng, 100)
    np.testing.assert_allclose(hand.qpos_to_pose(hand.pose_to_qpos(poses)), poses, atol=1e-9)
    # A rotation of 90 degrees about any axis (the lock of serial Euler hinges) is representable
    # and the map from rotation vector to rotation stays locally invertible there.
    for axis in np.eye(3):
        rv = axis * (np.pi / 2)
        R = geometry.rotvec_to_mat(rv)
        eps = 1e-6
        J = np.stack([(geometry.rotvec_to_mat(rv + eps * e) @ R.T - R @ R.T) / eps for e in np.eye(3)])
        w = np.stack([[j[2, 1], j[0, 2], j[1, 0]] for j in J])  # angular velocity per unit change
        assert abs(np.linalg.det(w)) > 0.5


def test_joint_ranges_honoured_in_simulation(model):
    """Drive every finger joint far past both ends of its range; MuJoCo's limits must hold."""
    data = mujoco.MjData(model)
    model_g0 = model.__copy__()
    rng = hand.joint_ranges()
    for side in (0, 1):
        mujoco.mj_resetData(model_g0, data)
        data.ctrl[6:] = rng[6:, side] + (1.0 if side else -1.0)
        for _ in range(900):  # 2 s
            mujoco.mj_step(model_g0, data)
        q = hand.qpos_to_pose(data.qpos)[6:]
        assert np.all(q >= rng[6:, 0] - 0.03) and np.all(q <= rng[6:, 1] + 0.03)
        # and the joints did move to the limit they were pushed against
        np.testing.assert_allclose(q, rng[6:, side], atol=0.03)


def test_root_rotation_pd_reaches_target(model):
    data = mujoco.MjData(model)
    target = np.array([0.4, -1.1, 0.9])
    data.ctrl[3:6] = target
    data.ctrl[:3] = 0
    for _ in range(1800):
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(hand.qpos_to_pose(data.qpos)[3:6], target, atol=0.02)


def test_clip_to_ranges():
    pose = np.zeros(26)
    pose[3:6] = [4.0, 0, 0]
    pose[6:] = 10.0
    c = hand.clip_to_ranges(pose)
    assert np.linalg.norm(c[3:6]) == pytest.approx(hand.ROOT_ROT_LIMIT)
    np.testing.assert_allclose(c[6:], hand.joint_ranges()[6:, 1])
