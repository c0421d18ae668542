"""Human-like hand trajectories: minimum-jerk moves between 26-D hand poses (pure functions).

Reaching and transport movements of the human arm follow the minimum-jerk profile
(Flash & Hogan 1985): s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, with zero velocity and acceleration
at both ends and a peak speed of 1.875 x the mean speed. Root rotations are interpolated along the
geodesic (slerp), finger angles linearly in s. A shake adds a sinusoid under a smooth envelope.

Pose layout: ``hoic.hand`` (root translation, root rotation vector, 20 finger angles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hoic.geometry import mat_to_rotvec, rotvec_to_mat

PEAK_FACTOR = 1.875  # peak / mean speed of a minimum-jerk move


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk progress s in [0, 1] for normalised time tau (clipped to [0, 1])."""
    t = np.clip(np.asarray(tau, float), 0.0, 1.0)
    return t**3 * (10.0 + t * (-15.0 + 6.0 * t))


def duration_for(distance: float, angle: float, peak_speed: float, peak_rate: float, minimum: float) -> float:
    """Seconds for a move of ``distance`` m and ``angle`` rad at the given peak speeds."""
    return max(minimum, PEAK_FACTOR * distance / peak_speed, PEAK_FACTOR * angle / peak_rate)


def interp_pose(p0: np.ndarray, p1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Poses (len(s), 26) between p0 and p1 (26,) at progress s (K,): slerp for the root rotation."""
    s = np.atleast_1d(np.asarray(s, float))
    out = p0[None, :] + s[:, None] * (p1 - p0)[None, :]
    R0, R1 = rotvec_to_mat(p0[3:6]), rotvec_to_mat(p1[3:6])
    rel = mat_to_rotvec(R0.T @ R1)
    out[:, 3:6] = mat_to_rotvec(R0[None] @ rotvec_to_mat(s[:, None] * rel[None]))
    return out


def rotation_angle(p0: np.ndarray, p1: np.ndarray) -> float:
    """Angle (rad) between the root rotations of two poses."""
    R = rotvec_to_mat(p0[3:6]).T @ rotvec_to_mat(p1[3:6])
    return float(np.linalg.norm(mat_to_rotvec(R)))


@dataclass(frozen=True)
class Move:
    """A minimum-jerk move from ``start`` to ``end`` (26,) over [t0, t0 + duration] seconds,
    optionally along an arc (``arc`` offset at mid-way), optionally with a shake:
    ``shake_amp`` (6,) root translation (m) / rotation (rad) amplitude at ``shake_hz``, faded in
    and out with a sin^2 envelope over the move."""

    t0: float
    duration: float
    start: np.ndarray
    end: np.ndarray
    shake_amp: np.ndarray | None = None
    shake_hz: float = 0.0
    arc: np.ndarray | None = None  # (3,) m: the path bulges by this much mid-way (sin^2 of progress)

    @property
    def t1(self) -> float:
        return self.t0 + self.duration

    def at(self, t: np.ndarray) -> np.ndarray:
        """Target poses (K, 26) at times t (K,) seconds."""
        t = np.atleast_1d(np.asarray(t, float))
        tau = (t - self.t0) / self.duration
        s = min_jerk(tau)
        out = interp_pose(self.start, self.end, s)
        if self.arc is not None:  # reaching movements curve: over obstacles, not through them
            out[:, :3] += np.sin(np.pi * s)[:, None] ** 2 * self.arc[None, :]
        if self.shake_amp is not None:
            tc = np.clip(tau, 0.0, 1.0)
            env = np.sin(np.pi * tc) ** 2
            wave = np.sin(2 * np.pi * self.shake_hz * (t - self.t0))
            off = (env * wave)[:, None] * self.shake_amp[None, :]
            out[:, :3] += off[:, :3]
            R = rotvec_to_mat(out[:, 3:6]) @ rotvec_to_mat(off[:, 3:6])
            out[:, 3:6] = mat_to_rotvec(R)
        return out
