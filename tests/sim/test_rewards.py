"""Mimic and physics rewards (Eq. 4-9, 14) and the curriculum, on poses with known answers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hoic import config, geometry
from hoic.sim import rewards as rw

CFG = config.load("config.yaml")["rewards"]
B = 3


def state(rng, B=B) -> rw.MotionState:
    return rw.MotionState(
        finger_angles=rng.normal(size=(B, 20)),
        hand_points=rng.normal(size=(B, 21, 3)) * 0.1,
        bone_rot=geometry.rotvec_to_mat(rng.normal(size=(B, 16, 3))),
        hand_vel=rng.normal(size=(B, 26)),
        object_pos=rng.normal(size=(B, 3)) * 0.1,
        object_quat=geometry.rotvec_to_quat(rng.normal(size=(B, 3))),
        object_lin_vel=rng.normal(size=(B, 3)),
        object_ang_vel=rng.normal(size=(B, 3)),
    )


def terms(sim, ref, f_res=None, tau_res=None, iteration=0):
    f_res = np.zeros((B, 3)) if f_res is None else f_res
    tau_res = np.zeros((B, 3)) if tau_res is None else tau_res
    return rw.reward_terms(sim, ref, f_res, tau_res, rw.curriculum(iteration, CFG), CFG)


def test_perfect_imitation_gives_exactly_one():
    ref = state(np.random.default_rng(0))
    same = dataclasses.replace(ref, object_quat=-ref.object_quat)  # q and -q: the same rotation
    for it in (0, 1234, 10**6):
        out = terms(same, ref, iteration=it)
        for name in rw.TERMS + ("hand", "opose", "object", "mimic", "reward"):
            np.testing.assert_allclose(out[name], 1.0, rtol=0, atol=1e-15)
        assert np.all(out["reward"] == 1.0) and np.all(out["mimic"] == 1.0)


def test_every_term_known_value_and_below_one_otherwise():
    rng = np.random.default_rng(1)
    ref = state(rng)
    ks = rw.curriculum(0, CFG)
    R = geometry.rotvec_to_mat(np.array([0.0, 0.3, 0.0]))
    spin = geometry.quat_mul(ref.object_quat, geometry.rotvec_to_quat([0.2, 0, 0]))
    rep = dataclasses.replace
    cases = {
        "pose": (rep(ref, finger_angles=ref.finger_angles + np.r_[0.1, np.zeros(19)]), 0.1),
        "joint": (rep(ref, hand_points=ref.hand_points + [0.0, 0.0, 0.02]), 0.02 * np.sqrt(21)),
        "orient": (rep(ref, bone_rot=ref.bone_rot @ R), 16 * 0.3),
        "vel": (rep(ref, hand_vel=ref.hand_vel + 2.0 * np.eye(26)[3]), 2.0),
        "opos": (rep(ref, object_pos=ref.object_pos + [0.03, 0.04, 0.0]), 0.05),
        "orot": (rep(ref, object_quat=spin), 0.2),
        "ovel": (
            rep(
                ref,
                object_lin_vel=ref.object_lin_vel + [3, 0, 0],
                object_ang_vel=ref.object_ang_vel + [0, 4, 0],
            ),
            5.0,
        ),
    }
    for name, (sim, err) in cases.items():
        out = terms(sim, ref)
        np.testing.assert_allclose(out[name], np.exp(-ks[name] * err), rtol=1e-9)
        others = [t for t in rw.TERMS if t != name]
        assert all(np.all(out[t] == 1.0) for t in others), name
        assert np.all(out["mimic"] < 1.0) and np.all(out["reward"] < 1.0), name
        group = "hand" if name in rw.HAND_TERMS else "object"
        w = CFG["weights"]
        members = rw.HAND_TERMS if group == "hand" else rw.OBJECT_TERMS
        want = 1.0 - w[name] / sum(w[t] for t in members) * (1.0 - np.exp(-ks[name] * err))
        np.testing.assert_allclose(out[group], want, rtol=1e-12)


def test_object_pose_combination():
    rng = np.random.default_rng(2)
    ref = state(rng)
    sim = dataclasses.replace(ref, object_pos=ref.object_pos + [0.05, 0, 0])
    out = terms(sim, ref)
    w = CFG["weights"]
    r_opos = np.exp(-CFG["k"]["opos"] * 0.05)
    np.testing.assert_allclose(out["opose"], (w["opos"] * r_opos + w["orot"]) / (w["opos"] + w["orot"]))
    np.testing.assert_allclose(
        out["object"], (w["opos"] * r_opos + w["orot"] + w["ovel"]) / (w["opos"] + w["orot"] + w["ovel"])
    )


def test_physics_reward_and_product():
    ref = state(np.random.default_rng(3))
    f_res = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    tau_res = np.array([[0.0, 0.0, 0.0], [0.0, 0.06, 0.08], [0.0, 0.0, 0.0]])
    out = terms(ref, ref, f_res, tau_res, iteration=5000)
    k = CFG["curriculum"]["phys"]["end"]
    w = CFG["torque_weight"]
    np.testing.assert_allclose(out["phys"], np.exp(-k * np.array([5.0, w * 0.1, 0.0])))
    np.testing.assert_allclose(out["reward"], out["mimic"] * out["phys"])
    np.testing.assert_allclose(rw.physics_reward(f_res[0], tau_res[0], 2.0, 1.0), np.exp(-10.0))


def test_rows_are_independent():
    rng = np.random.default_rng(4)
    ref, sim = state(rng), state(rng)
    out = terms(sim, ref)
    for i in range(B):
        fields = rw.MotionState.__dataclass_fields__
        sim_i = rw.MotionState(**{f: getattr(sim, f)[i : i + 1] for f in fields})
        ref_i = rw.MotionState(**{f: getattr(ref, f)[i : i + 1] for f in fields})
        single = rw.reward_terms(sim_i, ref_i, np.zeros((1, 3)), np.zeros((1, 3)), rw.curriculum(0, CFG), CFG)
        for name, v in single.items():
            np.testing.assert_allclose(out[name][i], v[0], rtol=1e-12)


def test_curriculum_endpoints_and_monotone():
    c = CFG["curriculum"]
    start, mid, end, later = (
        rw.curriculum(i, CFG) for i in (0, c["iterations"] // 2, c["iterations"], 10**7)
    )
    for t in ("pose", "joint", "phys"):
        assert start[t] == c[t]["start"] and end[t] == c[t]["end"] and later[t] == c[t]["end"]
        assert mid[t] == pytest.approx(0.5 * (c[t]["start"] + c[t]["end"]))
    assert (start["pose"], end["pose"], start["joint"], end["joint"]) == (6.0, 1.3, 12.0, 2.7)
    assert (start["phys"], end["phys"]) == (0.1, 1.1)
    ks = [rw.curriculum(i, CFG) for i in range(0, 4000, 250)]
    assert all(a["pose"] >= b["pose"] and a["phys"] <= b["phys"] for a, b in zip(ks, ks[1:], strict=False))
    for t in rw.TERMS:
        if t not in c:
            assert start[t] == later[t] == CFG["k"][t]


def test_bad_config_and_shapes():
    with pytest.raises(rw.RewardConfigError, match="unknown"):
        rw.RewardConfig.from_section(**CFG, extra=1)
    with pytest.raises(rw.RewardConfigError, match="in both"):
        rw.RewardConfig.from_section(**{**CFG, "k": {**CFG["k"], "pose": 1.0}})
    with pytest.raises(rw.RewardConfigError, match="missing"):
        rw.RewardConfig.from_section(**{**CFG, "k": {t: v for t, v in CFG["k"].items() if t != "vel"}})
    with pytest.raises(rw.RewardConfigError, match="weights"):
        rw.RewardConfig.from_section(**{**CFG, "weights": {**CFG["weights"], "pose": -1.0}})
    ref = state(np.random.default_rng(5))
    with pytest.raises(ValueError, match="hand_points"):
        terms(dataclasses.replace(ref, hand_points=ref.hand_points[:, :5]), ref)
