"""env.backend: warp (hoic/sim/warp_backend.py) against the C engine, on the CPU device.

MuJoCo Warp computes in float32, and this scene's contact dynamics amplify a float32 rounding of
the state to millimetres within one policy step (the C engine started from the rounded state
differs from itself by as much). So the parity is stated from the *same* float32 state: one
policy step (15 substeps) of the same actions gives the same hand and object to 0.5 mm, the same
contacts and the same reward terms to 0.02; and the read-out of a state is the C engine's own.
The first use compiles MuJoCo Warp's kernels (about 50 s on 2 cores; cached in ~/.cache/warp).
"""

from __future__ import annotations

import numpy as np
import pytest

from hoic.sim.env import ImitationEnv
from hoic.testing.demo import demo_reference

E = 8


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    ref = demo_reference(tmp_path_factory.mktemp("demo"), frames=20, clips=2)
    c = ImitationEnv(ref, num_envs=E, seed=0, num_threads=1)
    w = ImitationEnv(ref, num_envs=E, seed=0, num_threads=1, backend="warp", warp_device="cpu")
    yield c, w
    c.close()
    w.close()


def _same_float32_state(c, w, frames):
    """Both envs at the reference states of ``frames``, rounded to float32 (warp's precision)."""
    c.reset_to(np.arange(E), frames)
    q = c.frame.qpos.astype(np.float32).astype(float)
    v = c.frame.qvel.astype(np.float32).astype(float)
    for env in (c, w):
        env.sim.set_state(np.arange(E), q, v)
        env.frame_idx[:] = frames
        env.episode_length[:] = 0


def _points(fr):
    return np.concatenate([fr.body_pos, fr.tip_pos], axis=1)


def test_one_policy_step_matches_the_c_engine(pair):
    c, w = pair
    rng = np.random.default_rng(5)
    _same_float32_state(c, w, np.arange(E) * 4)
    a = rng.uniform(-0.3, 0.3, (E, c.num_actions))
    rc, rw = c.step(a), w.step(a)
    fc, fw = c.frame, w.frame
    assert (fc.contact_valid.sum(axis=1) > 0).sum() >= E // 2  # contact-rich states were compared
    np.testing.assert_array_less(np.linalg.norm(fw.object_pos - fc.object_pos, axis=1), 5e-4)
    np.testing.assert_array_less(np.linalg.norm(_points(fw) - _points(fc), axis=2).max(axis=1), 5e-4)
    assert np.abs(fw.qvel[:, 26:29] - fc.qvel[:, 26:29]).max() < 0.05  # m/s
    assert (fw.contact_valid.sum(axis=1) == fc.contact_valid.sum(axis=1)).mean() >= 0.75
    assert not rw.diverged.any()
    for name, v in rc.terms.items():
        if name.startswith("num_") or name.endswith("_error"):
            continue
        np.testing.assert_allclose(rw.terms[name], v, atol=0.02, err_msg=name)
    np.testing.assert_allclose(rw.reward, rc.reward, atol=0.02)


def test_readout_of_a_state_is_the_c_engines(pair):
    """After a step, warp's decoded frame equals the C engine's kinematics and contacts of the
    very state warp returned (float32 precision)."""
    c, w = pair
    _same_float32_state(c, w, np.arange(E) * 3 + 1)
    w.step(np.zeros((E, w.num_actions)))
    fw = w.frame
    c.sim.set_state(np.arange(E), fw.qpos, fw.qvel)  # the C engine's read-out of warp's state
    fc = c.frame
    np.testing.assert_allclose(fw.body_pos, fc.body_pos, atol=1e-5)
    np.testing.assert_allclose(fw.body_rot, fc.body_rot, atol=1e-5)
    np.testing.assert_allclose(fw.object_com, fc.object_com, atol=1e-5)
    np.testing.assert_allclose(fw.body_vel, fc.body_vel, atol=1e-3)
    assert (fw.contact_valid.sum(axis=1) == fc.contact_valid.sum(axis=1)).all()
    v = fc.contact_valid
    assert v.any()
    np.testing.assert_allclose(np.sort(fw.contact_dist[v]), np.sort(fc.contact_dist[v]), atol=1e-5)
