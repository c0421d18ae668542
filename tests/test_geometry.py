"""The closed-form rotation maps of hoic.geometry against scipy's Rotation (the reference)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoic import geometry


def _rotvecs():
    rng = np.random.default_rng(0)
    axes = rng.normal(size=(400, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    # tiny (series branch), ordinary, near pi and beyond pi angles
    ang = np.concatenate([np.full(50, 1e-7), rng.uniform(1e-4, 3.0, 250), np.full(50, np.pi - 1e-6),
                          rng.uniform(np.pi, 2 * np.pi, 50)])
    return np.vstack([axes * ang[:, None], np.zeros((1, 3))])


def test_rotvec_and_quat_maps_agree_with_scipy():
    r = _rotvecs()
    ref = Rotation.from_rotvec(r)
    np.testing.assert_allclose(geometry.rotvec_to_mat(r), ref.as_matrix(), atol=1e-12)
    q_ref = np.roll(ref.as_quat(), 1, axis=-1)
    q_ref *= np.where(q_ref[:, :1] < 0, -1.0, 1.0)
    q = geometry.rotvec_to_quat(r)
    np.testing.assert_allclose(q, q_ref, atol=1e-12)
    np.testing.assert_allclose(geometry.quat_to_mat(3.0 * q), ref.as_matrix(), atol=1e-12)
    back = geometry.quat_to_rotvec(-2.0 * q)  # any norm and sign
    np.testing.assert_allclose(back, Rotation.from_quat(np.roll(q, -1, axis=-1)).as_rotvec(), atol=1e-9)
    assert np.all(np.linalg.norm(back, axis=1) <= np.pi + 1e-9)


@pytest.mark.parametrize("shape", [(3,), (2, 5, 3)])
def test_maps_keep_leading_shapes(shape):
    r = np.random.default_rng(1).normal(size=shape)
    assert geometry.rotvec_to_mat(r).shape == shape[:-1] + (3, 3)
    assert geometry.rotvec_to_quat(r).shape == shape[:-1] + (4,)
    assert geometry.quat_to_rotvec(geometry.rotvec_to_quat(r)).shape == shape
    assert geometry.quat_to_mat(geometry.rotvec_to_quat(r)).shape == shape[:-1] + (3, 3)


def test_angles_between_rotations_agree_with_scipy():
    r = _rotvecs()
    base = Rotation.random(len(r), random_state=2)
    Ra, Rb = base.as_matrix(), (base * Rotation.from_rotvec(r)).as_matrix()
    want = np.linalg.norm(Rotation.from_rotvec(r).as_rotvec(), axis=1)  # angle in [0, pi]
    np.testing.assert_allclose(geometry.rot_angle_between(Ra, Rb), want, atol=1e-9)
    assert geometry.rot_angle_between(Ra[:50], Rb[:50]) == pytest.approx(1e-7, rel=1e-6)  # exact near 0
    qa, qb = base.as_quat()[:, [3, 0, 1, 2]], (base * Rotation.from_rotvec(r)).as_quat()[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(geometry.quat_angle_between(qa, -qb), want, atol=1e-9)
    # broadcasting one rotation against a (2, N) stack keeps the leading shape
    out = geometry.rot_angle_between(Ra[0], np.stack([Ra, Rb]))
    assert out.shape == (2, len(r))
    np.testing.assert_allclose(out[1], geometry.rot_angle_between(np.broadcast_to(Ra[0], Rb.shape), Rb))


def test_rotvec_apply_is_the_matrix_product():
    r = _rotvecs()
    v = np.random.default_rng(3).normal(size=r.shape)
    R = Rotation.from_rotvec(r).as_matrix()
    np.testing.assert_allclose(geometry.rotvec_apply(r, v), np.einsum("nij,nj->ni", R, v), atol=1e-12)
    np.testing.assert_allclose(geometry.rotvec_apply(-r, v), np.einsum("nji,nj->ni", R, v), atol=1e-12)


def test_plane_in_frame_keeps_the_points_on_the_plane():
    """Points on a plane of frame a lie on the plane expressed in frame b, and the normal stays unit."""
    rng = np.random.default_rng(3)
    T = np.eye(4)
    T[:3, :3] = geometry.rotvec_to_mat(rng.normal(size=3))
    T[:3, 3] = rng.normal(size=3)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    plane = np.append(n, 0.4)
    free = rng.normal(size=(20, 3))
    on_a = geometry.project_to_plane(free, plane)
    np.testing.assert_allclose(on_a @ n + 0.4, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(free - on_a, n), 0.0, atol=1e-12)  # moved along the normal
    on_b = geometry.transform_points(np.linalg.inv(T), on_a)
    pb = geometry.plane_in_frame(plane, T)
    np.testing.assert_allclose(on_b @ pb[:3] + pb[3], 0.0, atol=1e-12)
    assert abs(np.linalg.norm(pb[:3]) - 1) < 1e-12
    off = on_a[0] + 0.1 * n  # 0.1 above the plane stays 0.1 above it
    assert abs(geometry.transform_points(np.linalg.inv(T), off[None])[0] @ pb[:3] + pb[3] - 0.1) < 1e-12


def test_compiled_maps_take_strided_and_broadcast_inputs():
    """The per-step maps are compiled loops over flattened rows: a Fortran-ordered or strided input
    and a broadcast one give what numpy's own formulas give (a gufunc cache crashed on the first)."""
    rng = np.random.default_rng(3)
    r = np.asfortranarray(rng.normal(size=(40, 3)))
    v = rng.normal(size=(80, 3))[::2]  # strided rows
    q = np.asfortranarray(rng.normal(size=(40, 4)))
    np.testing.assert_allclose(geometry.cross(r, v), np.cross(r, v), atol=1e-15)
    np.testing.assert_allclose(geometry.cross(r[0], v), np.cross(r[0], v), atol=1e-15)
    by_matrix = np.einsum("nij,nj->ni", geometry.rotvec_to_mat(r), v)
    np.testing.assert_allclose(geometry.rotvec_apply(r, v), by_matrix, atol=1e-12)
    want = Rotation.from_quat(q[:, [1, 2, 3, 0]]).magnitude()
    np.testing.assert_allclose(np.linalg.norm(geometry.quat_to_rotvec(q), axis=1), want, atol=1e-12)
    rot = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    want = (rot[:1].inv() * rot).magnitude()
    np.testing.assert_allclose(geometry.quat_angle_between(q[:1], q), want, atol=1e-12)
    with pytest.raises(ValueError, match="cross"):
        geometry.cross(np.ones(4), np.ones(4))


def test_rodrigues_matrix_has_numpys_bits():
    """The compiled Rodrigues map rounds as the numpy formula (1 - b t^2) I + b (r r^T) + a [r]x
    does: the synthetic captures are a chaotic function of it (one changed association changed
    the demo's test capture from its 27th frame on)."""
    r = np.random.default_rng(5).normal(size=(500, 3))
    t2 = np.sum(r * r, axis=-1)
    t = np.sqrt(t2)
    a, b = np.sin(t) / t, (1.0 - np.cos(t)) / (t * t)
    R = b[:, None, None] * (r[:, :, None] * r[:, None, :])
    d = 1.0 - b * t * t
    R[:, [0, 1, 2], [0, 1, 2]] += d[:, None]
    ax, ay, az = a * r[:, 0], a * r[:, 1], a * r[:, 2]
    R[:, 0, 1] -= az
    R[:, 1, 0] += az
    R[:, 0, 2] += ay
    R[:, 2, 0] -= ay
    R[:, 1, 2] -= ax
    R[:, 2, 1] += ax
    np.testing.assert_array_equal(geometry.rotvec_to_mat(r), R)
