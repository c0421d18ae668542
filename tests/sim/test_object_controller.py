"""Base object controller (hoic/sim/object_controller.py): gains of the sampled loop, the capped
feedback, the free-body state it reads between substep chunks, and updates within a policy step."""

from __future__ import annotations

import numpy as np
import pytest

from hoic import geometry
from hoic.sim import object_controller as oc
from hoic.sim.env import ImitationEnv


def _held_error(kp: float, kd: float, hold: float, seconds: float = 2.0, sub: int = 15) -> np.ndarray:
    """|x| of a unit mass, 1 cm off its target, under a = -kp x - kd v held for ``hold`` s (exact
    integration in ``sub`` substeps), per hold."""
    x, v, out = 0.01, 0.0, []
    h = hold / sub
    for _ in range(int(round(seconds / hold))):
        a = -kp * x - kd * v
        for _ in range(sub):
            x, v = x + h * v + 0.5 * h * h * a, v + h * a
        out.append(abs(x))
    return np.array(out)


@pytest.mark.parametrize("hz", [2.0, 8.0, 30.0])
def test_sampled_gains_are_stable_where_continuous_gains_held_over_a_step_diverge(hz):
    T = 1.0 / 30.0
    err = _held_error(*oc.pd_gains(hz, 1.0, T), T)
    assert err[-1] < 1e-4 and err.max() <= 0.0101  # converges, no overshoot past the start
    cont = _held_error(*oc.pd_gains(hz, 1.0, 0.0), T)
    if hz >= 8.0:
        assert cont[-1] > 0.01  # wn T > 1: the held continuous PD grows
    # the continuous gains are the limit of a short hold
    np.testing.assert_allclose(oc.pd_gains(hz, 1.0, 1e-6), oc.pd_gains(hz, 1.0, 0.0), rtol=1e-3)


def test_feedback_cap_limits_the_pd_part_and_never_the_feed_forward():
    E = 2
    inertia = np.diag([2e-4, 3e-4, 1e-4])
    args = dict(
        com=np.zeros((E, 3)), com_vel=np.zeros((E, 3)), rot=np.repeat(np.eye(3)[None], E, 0),
        quat=np.tile([1.0, 0, 0, 0], (E, 1)), ang_vel=np.zeros((E, 3)),
        ref_com=np.array([[0.0, 0, 0.001], [0.0, 0, 0.5]]), ref_com_vel=np.zeros((E, 3)),
        ref_com_acc=np.zeros((E, 3)), ref_quat=np.tile([1.0, 0, 0, 0], (E, 1)), ref_ang_vel=np.zeros((E, 3)),
        ref_ang_acc=np.zeros((E, 3)), mass=0.1, inertia_local=inertia, gravity=np.array([0, 0, -9.81]),
        frequency_hz=4.0, damping_ratio=1.0, s=1.0,
    )  # fmt: skip
    free = oc.base_wrench(**args)
    capped = oc.base_wrench(**args, max_feedback_g=2.0)
    weight = 0.1 * 9.81
    # 1 mm off: the PD part is far below the cap, nothing changes
    np.testing.assert_allclose(capped[0], free[0])
    # 50 cm off: the PD part is cut to 2 m|g| on top of the weight the feed-forward carries
    assert free[1, 2] > 10 * weight
    assert capped[1, 2] == pytest.approx(weight + 2.0 * weight)


def test_free_body_state_is_what_the_sim_frame_reads(tmp_path):
    from hoic.testing.demo import demo_reference

    ref = demo_reference(tmp_path, frames=20, clips=1)
    env = ImitationEnv(ref, num_envs=1, num_threads=1)
    ix = env.index
    qpos = env.ref_qpos[5].copy()
    qpos[ix.object_qpos + 2] += 0.1  # lifted off the table and spinning about a tilted axis
    qpos[ix.object_qpos + 3 : ix.object_qpos + 7] = geometry.rotvec_to_quat(np.array([0.3, -0.2, 0.5]))
    qvel = np.zeros(32)
    qvel[ix.object_qvel : ix.object_qvel + 6] = [0.2, -0.1, 0.3, 1.0, -2.0, 0.5]
    env.sim.set_state([0], qpos[None], qvel[None])
    fr = env.sim.frame
    com, com_vel, rot, quat, w = oc.free_body_state(
        qpos[None, ix.object_qpos : ix.object_qpos + 7], qvel[None, ix.object_qvel : ix.object_qvel + 6],
        ix.com_local,
    )  # fmt: skip
    np.testing.assert_allclose(com, fr.object_com, atol=1e-9)
    np.testing.assert_allclose(com_vel, fr.object_cvel[:, 3:], atol=1e-9)
    np.testing.assert_allclose(w, fr.object_cvel[:, :3], atol=1e-9)
    np.testing.assert_allclose(rot, fr.object_rot, atol=1e-9)
    env.close()


def test_updates_within_a_step_hold_a_pushed_object_closer(tmp_path):
    """A box pushed sideways by a constant 3 m|g| within each policy step (a hand pressing on it),
    its reference still: recomputed five times a step, the sampled loop's gains are those of a
    five times shorter hold, and the push moves the box less than under a once-per-step wrench."""
    from tests.sim.test_env import _lifted_reference

    ref, _ = _lifted_reference(tmp_path, frames=40)
    ref.object_pose[:] = ref.object_pose[:1]
    errs = {}
    for updates in (1, 5):
        env = ImitationEnv(ref, num_envs=1, num_threads=1, terminate=False, compensation=True,
                           object_controller={"floor": 1.0, "frequency_hz": 8.0, "updates_per_step": updates})  # fmt: skip
        env._precompute_reference()
        env.reset_to([0], [0])
        push = np.zeros((1, 32))
        weight = env.index.mass * 9.81
        push[0, 26] = 3.0 * weight / env.action_scales["force"]  # the policy's residual force along x
        e = []
        for _ in range(30):
            res = env.step(push)
            e.append(res.terms["object_position_error"][0])
        errs[updates] = np.array(e[10:])
        env.close()
    assert errs[5].mean() < 0.5 * errs[1].mean()
