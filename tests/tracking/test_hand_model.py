"""The tracker's capsule hand: same kinematics as hoic.hand, exact Jacobians, signed distances."""

from __future__ import annotations

import numpy as np
import pytest

from hoic import geometry
from hoic.hand import HandKinematics, joint_ranges
from hoic.tracking.hand_model import CapsuleHand, mat_to_rotvec, rotvec_to_mat


def random_pose(rng):
    jr = joint_ranges()
    return np.r_[rng.normal(size=3) * 0.1, rng.normal(size=3), rng.uniform(jr[6:, 0], jr[6:, 1])]


def test_forward_matches_hand_kinematics():
    hk, ch = HandKinematics(), CapsuleHand()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = random_pose(rng)
        st, fk = ch.forward(q), hk.forward(q)
        np.testing.assert_allclose(st.body_pos, fk.body_pos, atol=1e-12)
        np.testing.assert_allclose(st.body_rot, fk.body_rot, atol=1e-12)
        np.testing.assert_allclose(st.tips, fk.tip_pos, atol=1e-12)
        a, b, r = hk.capsules_world(fk)
        np.testing.assert_allclose(st.cap_a, a, atol=1e-12)
        np.testing.assert_allclose(st.cap_b, b, atol=1e-12)
        np.testing.assert_allclose(ch.cap_radius, r)


def test_point_jacobian_matches_finite_differences():
    ch = CapsuleHand()
    rng = np.random.default_rng(1)
    q = random_pose(rng)
    st = ch.forward(q)
    body = rng.integers(0, ch.num_bodies, 12)
    x = st.body_pos[body] + rng.normal(size=(12, 3)) * 0.02
    local = np.einsum("nji,nj->ni", st.body_rot[body], x - st.body_pos[body])
    J = ch.point_jacobian(st, x, body)
    eps = 1e-6
    for j in range(26):
        d = np.zeros(26)
        d[j] = eps
        s2 = ch.forward(ch.apply_step(q, d))
        x2 = s2.body_pos[body] + np.einsum("nij,nj->ni", s2.body_rot[body], local)
        np.testing.assert_allclose(J[:, :, j], (x2 - x) / eps, atol=1e-5)
    n = rng.normal(size=(12, 3))
    np.testing.assert_allclose(
        ch.directional_jacobian(st, x, body, n), np.einsum("nc,ncj->nj", n, J), atol=1e-12
    )


def test_signed_distance_surface_points_and_sign():
    ch = CapsuleHand()
    st = ch.forward(np.zeros(26))
    rng = np.random.default_rng(2)
    x = st.body_pos.mean(axis=0) + rng.normal(size=(400, 3)) * 0.04
    d, k, s, n = ch.signed_distance(st, x)
    np.testing.assert_allclose(s + d[:, None] * n, x, atol=1e-12)  # x = surface point + d * normal
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
    # the palm centre is inside (the palm box is 27 mm thick), a point 5 cm behind the palm outside
    d0 = ch.signed_distance(st, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.05]]))[0]
    assert d0[0] == pytest.approx(-0.0135, abs=1e-9) and d0[1] == pytest.approx(0.05 - 0.0135, abs=1e-9)
    # a point on the index proximal capsule's axis lies one radius inside
    mid = 0.5 * (st.cap_a[0] + st.cap_b[0])
    assert ch.signed_distance(st, mid[None])[0][0] == pytest.approx(-ch.cap_radius[0], abs=1e-9)


def test_step_composes_world_rotation_and_scalar_rotations():
    rng = np.random.default_rng(3)
    q = random_pose(rng)
    delta = np.zeros(26)
    delta[3:6] = [0.1, -0.2, 0.05]
    q2 = CapsuleHand.apply_step(q, delta)
    want = geometry.rotvec_to_mat(delta[3:6]) @ geometry.rotvec_to_mat(q[3:6])
    np.testing.assert_allclose(geometry.rotvec_to_mat(q2[3:6]), want, atol=1e-12)
    for _ in range(20):
        r = rng.normal(size=3)
        r *= rng.uniform(0.0, 3.1) / np.linalg.norm(r)
        np.testing.assert_allclose(rotvec_to_mat(r), geometry.rotvec_to_mat(r), atol=1e-12)
        np.testing.assert_allclose(mat_to_rotvec(geometry.rotvec_to_mat(r)), r, atol=1e-9)
