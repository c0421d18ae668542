"""Base object controller: the wrench that the policy's compensation is a residual on.

A policy trained with a few million samples does not learn to grasp and hold an object from
tracked references whose fingers hover millimetres off the surface: the simulated object falls
within a few frames and every early termination costs the sample budget. Newer systems give the
object a virtual controller that the learned hand takes over from (DexMachina's decaying virtual
object controller); here it is a PD + feed-forward wrench on the object's centre of mass towards
the reference object pose, in world frame::

    f   = s m ( wn^2 (c~ - c) + 2 zeta wn (v~ - v) + a~ - g )
    tau = s ( I ( wn^2 e_R + 2 zeta wn (w~ - w) + alpha~ ) + w x I w ),   e_R = log(R~ R^T)

with the mass m and world inertia I of the object model, so the gains are one natural frequency
``wn = 2 pi frequency_hz`` and one damping ratio for any object.

The wrench is computed once per policy step and held over it (a zero-order hold of ``hold_s``);
continuous-time gains ``wn^2, 2 zeta wn`` held that long go unstable near wn T ~ 1 (4-5 Hz at
30 Hz). ``pd_gains`` instead places the poles of the *sampled* loop (a double integrator under a
held acceleration) at ``exp(s T)`` of the continuous ones: the same response at low frequency,
stable at any frequency (deadbeat as wn T grows), so refinement can hold the object as tightly
as its reference deserves. The scale ``s`` follows a
schedule over training (``scale``): ``start`` at iteration 0, linear down to ``floor`` at
``decay_fraction`` of the run, ``floor`` afterwards and at refinement.

Honesty: this wrench is not a contact. The surface contact model never sees it (its residual is
what the contacts cannot explain of the object's motion), so r_phys and the Phys. metric judge an
object held by it and not by the hand as implausible; refined.npz reports it (with the policy's
residual) as ``compensation_force`` / ``compensation_torque`` and metrics.csv as ``comp_pct``.

Pure array functions, batched over a leading axis E.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from hoic import config, geometry


def settings(cfg: dict | None) -> dict:
    """The ``env.object_controller`` section with the schema's defaults filled in."""
    return config.with_defaults("env.object_controller", cfg)


def scale(progress: float | None, cfg: dict) -> float:
    """Gain scale s at training progress (0 = first iteration, 1 = last); None = after training
    (refinement, evaluation): the floor. 0 when the controller is disabled."""
    if not cfg["enabled"]:
        return 0.0
    if progress is None:
        return float(cfg["floor"])
    f = float(cfg["decay_fraction"])
    x = 1.0 if f <= 0 else min(max(progress / f, 0.0), 1.0)
    return float(cfg["start"] + x * (cfg["floor"] - cfg["start"]))


def pd_gains(frequency_hz: float, damping_ratio: float, hold_s: float = 0.0) -> tuple[float, float]:
    """(kp, kd) per unit mass / inertia for an acceleration held over ``hold_s`` seconds.

    The sampled double integrator x+ = x + T v + T^2/2 a, v+ = v + T a under a = -kp x - kd v
    has the characteristic polynomial z^2 - (2 - kp T^2/2 - kd T) z + (1 - kd T + kp T^2/2);
    matching it to (z - z1)(z - z2), z_i = exp(s_i T) with s_i the continuous poles of
    (wn, zeta), gives kp = (1 - tr + det) / T^2, kd = (3 - tr - det) / (2 T) with tr = z1 + z2,
    det = z1 z2. As T -> 0 these tend to wn^2 and 2 zeta wn; ``hold_s`` = 0 returns those."""
    wn, zeta, T = 2.0 * np.pi * float(frequency_hz), float(damping_ratio), float(hold_s)
    if T <= 0.0:
        return wn * wn, 2.0 * zeta * wn
    # z1 + z2 = 2 exp(-zeta wn T) cosh(wn T sqrt(zeta^2 - 1)): cos for an underdamped pair
    tr = 2.0 * np.exp(-zeta * wn * T) * np.cosh(wn * T * np.sqrt(complex(zeta * zeta - 1.0))).real
    det = np.exp(-2.0 * zeta * wn * T)
    return (1.0 - tr + det) / (T * T), (3.0 - tr - det) / (2.0 * T)


def base_wrench(
    com: np.ndarray,
    com_vel: np.ndarray,
    rot: np.ndarray,
    quat: np.ndarray,
    ang_vel: np.ndarray,
    ref_com: np.ndarray,
    ref_com_vel: np.ndarray,
    ref_com_acc: np.ndarray,
    ref_quat: np.ndarray,
    ref_ang_vel: np.ndarray,
    ref_ang_acc: np.ndarray,
    mass: float,
    inertia_local: np.ndarray,
    gravity: np.ndarray,
    *,
    frequency_hz: float,
    damping_ratio: float,
    s: float,
    hold_s: float = 0.0,
    max_feedback_g: float | None = None,
) -> np.ndarray:
    """(E, 6) world force (N) and torque about the COM (N m) of the base controller (module
    docstring). Simulated state: com, com_vel (E, 3), rot (E, 3, 3) and the same rotation as quat
    (E, 4 wxyz, any norm), ang_vel (E, 3) (world); reference: ref_com, ref_com_vel, ref_com_acc,
    ref_quat, ref_ang_vel, ref_ang_acc; inertia_local (3, 3) in the object frame; ``hold_s``: how
    long the wrench is held (``pd_gains``); ``max_feedback_g``: the feedback (PD) part's force is
    capped at that many times the object's weight m |g|, its torque at the same times m |g| rho
    (rho the largest radius of gyration), so that a stiff controller cannot pin the object against
    the hand with forces many times its weight; the feed-forward part is never capped."""
    E = len(com)
    out = np.zeros((E, 6))
    if s == 0.0:
        return out
    kp, kd = pd_gains(frequency_hz, damping_ratio, hold_s)
    g = np.asarray(gravity)
    f_fb = mass * (kp * (ref_com - com) + kd * (ref_com_vel - com_vel))
    # the rotation error R_ref R^T as a rotation vector, composed in quaternions (closed form)
    e_rot = geometry.quat_to_rotvec(geometry.quat_mul(ref_quat, geometry.quat_conj(quat)))
    inertia = rot @ inertia_local @ np.swapaxes(rot, -1, -2)
    t_fb = (inertia @ (kp * e_rot + kd * (ref_ang_vel - ang_vel))[..., None])[..., 0]
    if max_feedback_g is not None:
        weight = mass * math.sqrt(float(g @ g))
        rho = _radius_of_gyration(float(mass), tuple(np.asarray(inertia_local, float).ravel()))
        f_fb = _cap(f_fb, max_feedback_g * weight)
        t_fb = _cap(t_fb, max_feedback_g * weight * rho)
    out[:, :3] = s * (f_fb + mass * (ref_com_acc - g[None]))
    Iw = (inertia @ ang_vel[..., None])[..., 0]
    out[:, 3:] = s * (t_fb + (inertia @ ref_ang_acc[..., None])[..., 0] + geometry.cross(ang_vel, Iw))
    return out


@functools.lru_cache(maxsize=16)
def _radius_of_gyration(mass: float, inertia: tuple) -> float:
    """The largest radius of gyration sqrt(max eig(I) / m) of one object (cached: called at every
    policy step with the same object)."""
    return float(np.sqrt(np.linalg.eigvalsh(np.reshape(inertia, (3, 3))).max() / mass))


def _cap(v: np.ndarray, limit: float) -> np.ndarray:
    """Rows of v (E, 3) scaled down to norm ``limit`` where longer."""
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return v * np.minimum(1.0, limit / np.maximum(n, 1e-300))


def free_body_state(qpos: np.ndarray, qvel: np.ndarray, com_local: np.ndarray) -> tuple:
    """The base controller's view of a free body from MuJoCo's free-joint coordinates: qpos (E, 7)
    (position, wxyz quaternion), qvel (E, 6) (origin velocity in world, angular velocity in the
    body frame) -> com, com_vel, rot, quat, ang_vel (world)."""
    quat = qpos[:, 3:7]
    rot = geometry.quat_to_mat(quat)
    arm = rot @ com_local
    ang_vel = (rot @ qvel[:, 3:6, None])[..., 0]
    return qpos[:, :3] + arm, qvel[:, :3] + geometry.cross(ang_vel, arm), rot, quat, ang_vel


def clip_gradient(
    x: np.ndarray, clip_start: np.ndarray, clip_length: np.ndarray, dt: float, backward: bool = False
) -> np.ndarray:
    """d/dt of per-frame values x (F, ...) inside each clip (central differences, one-sided at
    clip ends, zero for a one-frame clip): never across the border of two clips. ``backward``:
    (x_t - x_{t-1}) / dt (forward at a clip's first frame), which needs no later frame."""
    out = np.zeros_like(x, dtype=float)
    for a, n in zip(clip_start, clip_length, strict=True):
        if n < 2:
            continue
        seg = x[a : a + n]
        if backward:
            d = np.diff(seg, axis=0) / dt
            out[a : a + n] = np.concatenate([d[:1], d])
        else:
            out[a : a + n] = np.gradient(seg, dt, axis=0)
    return out
