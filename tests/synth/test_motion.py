"""Minimum-jerk trajectories (hoic/synth/motion.py)."""

from __future__ import annotations

import numpy as np
import pytest

from hoic.geometry import rotvec_to_mat
from hoic.synth.motion import Move, duration_for, interp_pose, min_jerk, rotation_angle


def test_min_jerk_profile():
    t = np.linspace(0, 1, 1001)
    s = min_jerk(t)
    assert s[0] == 0 and s[-1] == 1 and s[500] == pytest.approx(0.5)
    v = np.gradient(s, t)
    a = np.gradient(v, t)
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3 and abs(a[1]) < 0.1 and abs(a[-2]) < 0.1  # (peak 5.77)
    assert v.max() == pytest.approx(1.875, rel=1e-3)  # peak = 1.875 x mean speed


def test_interp_pose_slerps_the_root_rotation():
    p0, p1 = np.zeros(26), np.zeros(26)
    p1[:3] = [0.1, 0, 0]
    p1[3:6] = [0, 0, 1.2]
    p1[6:] = 0.5
    mid = interp_pose(p0, p1, np.array([0.5]))[0]
    assert np.allclose(mid[:3], [0.05, 0, 0]) and np.allclose(mid[6:], 0.25)
    assert rotation_angle(p0, mid) == pytest.approx(0.6)
    assert np.allclose(rotvec_to_mat(mid[3:6]), rotvec_to_mat([0, 0, 0.6]))


def test_move_arc_and_shake_vanish_at_the_ends():
    a, b = np.zeros(26), np.zeros(26)
    b[0] = 0.2
    mv = Move(
        1.0, 2.0, a, b, shake_amp=np.array([0.01, 0, 0, 0, 0, 0.1]), shake_hz=2.0, arc=np.array([0, 0, 0.05])
    )
    ends = mv.at(np.array([1.0, 3.0]))
    assert np.allclose(ends[0], a, atol=1e-9) and np.allclose(ends[1], b, atol=1e-9)
    assert mv.at(np.array([2.0]))[0, 2] == pytest.approx(0.05)


def test_duration_for_human_speeds():
    assert duration_for(0.3, 0.0, 0.5, 3.0, 0.2) == pytest.approx(1.875 * 0.3 / 0.5)
    assert duration_for(0.0, 2.0, 0.5, 2.0, 0.2) == pytest.approx(1.875)
    assert duration_for(0.0, 0.0, 0.5, 2.0, 0.4) == 0.4
