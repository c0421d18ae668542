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
