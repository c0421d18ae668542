"""Contact-aware references, training-free (the paper's "heuristic physics" row, after Hu et al.
2022): the kinematic estimate corrected so that its contacts can explain the object's motion.

The tracker keeps the fingers a few millimetres off the surface (its non-penetration term) and
its object pose jitters by a millimetre from frame to frame; neither a physics metric nor a PD
controller in the simulator can hold an object that way. Per capture, in order:

1. **Smoothing**: hand and object poses low-passed in time (zero-phase Gaussian, inside runs of
   tracked frames; rotations as sign-aligned quaternions).
2. **Rest**: runs of frames where the object lies still near the table (lowest vertex within
   ``rest_height_mm`` of the table top, speeds under ``rest_speed`` / ``rest_angular_speed``,
   measured over ``rest_window_s`` (the net motion across the window: the tracker's frame-to-frame
   jitter of a resting object, a degree or two per frame, cancels in it, a real motion does not);
   a body of revolution's spin about its axis does not count, ``revolution_axis``)
   hold one pose (the tracker's jitter is not motion): the run's mean pose tilted as little as
   needed (``support_pose``) for its collision model, set down on the table top, to be carried by
   the table's contacts; a run that needs more than ``rest_max_tilt_deg`` is no rest. The
   step between a rest pose and the motion fades out over a few frames (``fade_out``).
3. **Closing**: in the other frames (the object is lifted or moving: held), every finger whose
   capsules are within ``close_mm`` of the object's collision model (MuJoCo's own distances: what
   the simulation and the metrics' contacts see) curls (its three flexion joints together) until
   it reaches ``pad_depth_mm`` into it; in every frame a finger more than ``open_slack_mm``
   deeper than that lifts (``curl``) until it is not. The curl per finger is smoothed in time so
   that fingers close and open over a few frames.
4. **Contact forces**: the collision models placed at the corrected poses (the metric's own
   ``ContactProbe``), the object's accelerations by finite differences, and the surface contact
   model's QP (Sec. 3.2) give the per-contact forces and the residual wrench per frame
   (Newton-Euler: what the contacts cannot explain).

``squeeze_mm`` gives a second hand trajectory, ``reference_hand_pose``, whose pads go that much
deeper: the PD targets of the simulation, where a finger held at the surface would press with no
force. Refinement and training imitate it; the ``heuristic`` method's own output is ``hand_pose``.
Because a simulated hand has to follow it, the reference's openings are held over the curl's
smoothing width before it (``reference_open_hold_sigmas``: a tracked fingertip path through an
edge of the object needs its opening for a frame or two, which smoothing alone shrinks to a
fraction); with ``reference_table`` (off by default: docs/heuristic.md has both measured) its
fingers also open out of the table (``finger_table_depth``).

``work/<obj>/<cap>/heuristic.npz`` (T frames, K contacts; world frame, SI units)::

    hand_pose (T, 26), object_pose (T, 7)     the corrected motion (the ``heuristic`` method)
    reference_hand_pose (T, 26)               the same with the pads ``squeeze_mm`` deeper
    rest (T,) bool, closed (T, 5) bool        rest frames; fingers closed onto the object
    curl (T, 5)                               flexion added per finger (rad; < 0 opens)
    residual_force / residual_torque (T, 3)   what the contacts cannot explain
    net_contact_force / net_contact_torque (T, 3)
    contact_frame, contact_pos, contact_normal, contact_force (on the object), contact_hand_body
                                              (-1 = table), as in refined.npz
    fps, lost (T,), world_from_camera (when kinematic.npz has it)
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d, minimum_filter1d

from hoic import config, geometry, hand
from hoic.capture import CaptureError, save_npz
from hoic.eval import metrics
from hoic.eval.scene import ContactProbe, MeshSDF, points_in_object_frame
from hoic.learn.dataset import runs

log = logging.getLogger(__name__)


def settings(cfg: dict | None) -> dict:
    """The ``heuristic`` section with the schema's defaults filled in."""
    return config.with_defaults("heuristic", cfg)


# ------------------------------------------------------------------------------ pure functions
def smooth_quaternions(q: np.ndarray, sigma: float) -> np.ndarray:
    """(T, 4) wxyz -> Gaussian-smoothed unit quaternions (signs aligned to the previous frame
    first, so q and -q do not average to zero; fine for the small angles between frames)."""
    q = np.array(q, float)
    if len(q) > 1:  # flip q_t where it points away from q_{t-1}, accumulated along the sequence
        flips = np.cumprod(np.where(np.einsum("ti,ti->t", q[1:], q[:-1]) < 0, -1.0, 1.0))
        q[1:] *= flips[:, None]
    if sigma > 0 and len(q) > 1:
        q = gaussian_filter1d(q, sigma, axis=0, mode="nearest")
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def smooth_motion(
    hand_pose: np.ndarray, object_pose: np.ndarray, ok: np.ndarray, sigma: float
) -> tuple[np.ndarray, np.ndarray]:
    """Zero-phase Gaussian smoothing of hand (T, 26) and object (T, 7) poses inside each run of
    ``ok`` frames; other frames are left as they are."""
    h, o = np.array(hand_pose, float), np.array(object_pose, float)
    if sigma <= 0:
        return h, o
    for a, b in runs(ok):
        if b - a < 2:
            continue
        seg = h[a:b]
        seg[:, :3] = gaussian_filter1d(seg[:, :3], sigma, axis=0, mode="nearest")
        seg[:, 6:] = gaussian_filter1d(seg[:, 6:], sigma, axis=0, mode="nearest")
        seg[:, 3:6] = geometry.quat_to_rotvec(smooth_quaternions(geometry.rotvec_to_quat(seg[:, 3:6]), sigma))
        o[a:b, :3] = gaussian_filter1d(o[a:b, :3], sigma, axis=0, mode="nearest")
        o[a:b, 3:] = smooth_quaternions(o[a:b, 3:], sigma)
    return h, o


def lowest_height(object_pose: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """(T,) world z of the object's lowest vertex (vertices (V, 3) in the object frame)."""
    R = geometry.quat_to_mat(object_pose[:, 3:7])
    return (np.einsum("tij,vj->tvi", R, vertices)[..., 2] + object_pose[:, None, 2]).min(axis=1)


REVOLUTION_TEST_DEG = (30.0, 60.0, 90.0, 120.0)


def revolution_axis(surface: np.ndarray, other: np.ndarray, tol: float) -> np.ndarray | None:
    """The axis (3,) of a body of revolution, or None. ``surface`` and ``other`` are two independent
    samples of the object's surface (object frame); the object is one when, turned about one of its
    principal axes by each of ``REVOLUTION_TEST_DEG``, ``surface`` lies as close to ``other`` as it
    does unturned (the samples' own spacing) plus ``tol`` (m, mean distance): a tracked bottle
    spins freely about that axis, since nothing in its depth or colour shows the spin. A box (even
    with two equal principal moments: a square prism) fails at 45 degrees."""
    from scipy.spatial import cKDTree
    from scipy.spatial.transform import Rotation

    centre = surface.mean(axis=0)
    p, tree = surface - centre, cKDTree(other - centre)
    spacing = tree.query(p)[0].mean()
    for axis in np.linalg.eigh(np.cov(p.T))[1].T:
        turned = (Rotation.from_rotvec(axis * np.radians(a)).apply(p) for a in REVOLUTION_TEST_DEG)
        if all(tree.query(q)[0].mean() - spacing < tol for q in turned):
            return axis
    return None


def mean_pose(pose: np.ndarray) -> np.ndarray:
    """(7,) the mean position and (sign-aligned, normalised) mean rotation of poses (N, 7)."""
    q = smooth_quaternions(pose[:, 3:], 0.0).mean(axis=0)
    return np.r_[pose[:, :3].mean(axis=0), q / np.linalg.norm(q)]


def without_spin(turn: np.ndarray, R: np.ndarray, axis: np.ndarray | None) -> np.ndarray:
    """World rotation vectors (T, 3) less their part about a body of revolution's ``axis`` (object
    frame) at rotations ``R`` (T, 3, 3): the spin that nothing in the image shows. None: as given."""
    if axis is None:
        return turn
    ax = R @ axis
    return turn - np.einsum("ti,ti->t", turn, ax)[:, None] * ax


def rest_frames(
    object_pose: np.ndarray,
    vertices: np.ndarray,
    com_local: np.ndarray,
    fps: float,
    table_height: float | None,
    ok: np.ndarray,
    height: float,
    speed: float,
    angular_speed: float,
    axis: np.ndarray | None = None,
    window: int = 1,
) -> np.ndarray:
    """(T,) bool: the object lies still on the table (module docstring, step 2). ``axis``: a body of
    revolution's axis (object frame, ``revolution_axis``); its spin about it is not motion.
    ``window``: frames on each side over which the speeds are the net motion (1: central
    differences)."""
    T = len(object_pose)
    if table_height is None or T < 3:
        return np.zeros(T, bool)
    k = max(1, int(window))
    a_idx = np.maximum(np.arange(T) - k, 0)
    b_idx = np.minimum(np.arange(T) + k, T - 1)
    span = (b_idx - a_idx) / fps
    com = metrics.object_com_trajectory(object_pose, com_local)
    v = np.linalg.norm(com[b_idx] - com[a_idx], axis=1) / span
    R = geometry.quat_to_mat(object_pose[:, 3:7])
    # the net rotation across the window, as a world-frame rotation vector
    turn = without_spin(geometry.mat_to_rotvec(R[b_idx] @ np.swapaxes(R[a_idx], 1, 2)), R, axis)
    w = np.linalg.norm(turn, axis=1) / span
    low = lowest_height(object_pose, vertices) - table_height
    return ok & (np.abs(low) < height) & (v < speed) & (w < angular_speed)


def trim_rest(
    object_pose: np.ndarray,
    rest: np.ndarray,
    tol_m: float,
    tol_rad: float,
    axis: np.ndarray | None = None,
    iterations: int = 10,
) -> np.ndarray:
    """(T,) bool: each run of ``rest`` without the frames at its ends whose pose lies farther than
    ``tol_m`` or ``tol_rad`` from the run's mean pose (recomputed over what is left, until it
    stops changing). ``axis``: a body of revolution's axis (object frame); spin about it is no
    departure.

    Why: the rest test reads the net motion across a window, so a run reaches a few frames into
    the lift-off and the set-down (a pose that has already moved mm or degrees); held at the run's
    pose, those frames, and the fade out of them, put the object where it no longer is. Inside a
    run the tracker's jitter stays (that is what the held pose removes)."""
    out = np.array(rest, bool)
    for a, b in runs(out):
        R = geometry.quat_to_mat(object_pose[a:b, 3:7])
        lo, hi = 0, b - a  # the kept part, relative to a
        for _ in range(iterations):
            m = mean_pose(object_pose[a + lo : a + hi])
            pos = np.linalg.norm(object_pose[a:b, :3] - m[:3], axis=1)
            turn = without_spin(geometry.mat_to_rotvec(R @ geometry.quat_to_mat(m[3:]).T), R, axis)
            inside = (pos <= tol_m) & (np.linalg.norm(turn, axis=1) <= tol_rad)
            inside[:lo] = inside[hi:] = False  # a trimmed end stays trimmed
            if not inside.any():
                lo = hi = 0
                break
            new = int(np.argmax(inside)), len(inside) - int(np.argmax(inside[::-1]))
            if new == (lo, hi):
                break
            lo, hi = new
        out[a : a + lo] = False
        out[a + hi : b] = False
    return out


def support_pose(
    pose: np.ndarray,
    vertices: np.ndarray,
    com_local: np.ndarray,
    table_height: float,
    support_m: float,
    inset_m: float,
    max_tilt: float,
    step: float,
    carried=None,
) -> np.ndarray | None:
    """The resting pose (7,) nearest ``pose`` that the table can carry, or None.

    Candidates are ``pose`` tilted about its centre of mass (world x and y, a grid of ``step`` rad
    out to ``max_tilt``; the heading is kept) and lowered until its lowest collision vertex touches
    the table top. The first in order of tilt angle whose vertices within ``support_m`` of the table
    hold the centre of mass's vertical inside their convex hull, ``inset_m`` from its edge, wins:
    the weight then needs no torque from the table, and contacts at those vertices explain it.
    ``carried`` (pose -> bool), when given, must also accept the candidate: the contacts that
    MuJoCo's collider reports there (a few per convex part, not every near vertex) must carry it.

    Why not let the simulator settle the object: a rigid object falls onto the face of its
    *reconstructed* underside, which the camera never sees and which is the reconstruction's worst
    part; the demo banana settled 3-5 degrees away from the tracked pose (itself about 2 degrees
    from the truth), while a tilt of 2.5-4 degrees finds a supported pose with ``support_m`` = 1 mm,
    within the reconstruction's accuracy. None: no pose within ``max_tilt`` stands (the object is
    held, or tips over)."""
    from scipy.spatial import ConvexHull, QhullError

    R0 = geometry.quat_to_mat(pose[3:7])
    com = pose[:3] + R0 @ com_local
    rel = (np.asarray(vertices, float) - com_local) @ R0.T  # world offsets from the COM
    g = np.arange(-max_tilt, max_tilt + 0.5 * step, step)
    tx, ty = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    tilt = np.stack([tx, ty, np.zeros_like(tx)], axis=1)
    angle = np.linalg.norm(tilt, axis=1)
    order = np.argsort(angle, kind="stable")
    Rt = geometry.rotvec_to_mat(tilt[order[angle[order] <= max_tilt + 1e-12]])  # nearest first
    heights = rel @ Rt[:, 2, :].T  # (V, K): each vertex's height above the COM per candidate
    for k in range(len(Rt)):
        z = heights[:, k]
        low = z <= z.min() + support_m
        if low.sum() < 3:
            continue
        xy = rel[low] @ Rt[k, :2, :].T
        try:
            eq = ConvexHull(xy).equations
        except QhullError:  # collinear: an edge, not a face
            continue
        if np.all(eq[:, 2] <= -inset_m):  # the COM (the origin here) lies inside, inset
            R = Rt[k] @ R0
            c = np.array([com[0], com[1], table_height - z.min()])
            out = np.r_[c - R @ com_local, geometry.mat_to_quat(R)]
            if carried is None or carried(out):
                return out
    return None


def table_carries(probe: ContactProbe, pose: np.ndarray, tolerance: float = 1e-3) -> bool:
    """True when the object held still at ``pose`` (7,), the hand out of reach, is carried by its
    table contacts at ``probe``'s margin: the surface contact model leaves a residual under
    ``tolerance`` of its weight (the Phys. metric's own test, at rest)."""
    o = np.repeat(np.asarray(pose, float)[None], 3, axis=0)
    h = np.zeros((3, hand.NUM_DOF))
    h[:, :3] = pose[:3] + np.array([0.0, 0.0, 1.0])
    cts = probe.contacts(h, o)
    if len(cts) == 0:
        return False
    res = probe.explain_motion(cts, o, 30.0)[0]  # three still frames: no acceleration at any rate
    r = np.linalg.norm(res.f_res[1]) + np.linalg.norm(res.tau_res[1])
    return bool(r < tolerance * probe.mass * np.linalg.norm(probe.gravity))


def hold_rest(
    object_pose: np.ndarray,
    rest: np.ndarray,
    vertices: np.ndarray,
    com_local: np.ndarray,
    table_height: float | None,
    cfg: dict,
    carried=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Each run of rest frames holds one pose: the run's mean position and rotation, set down on
    the table in the nearest pose the table carries (``support_pose``). Returns the poses and the
    rest mask: a run with no such pose within ``rest_max_tilt_deg`` is no rest (the object leans
    on the hand) and keeps its tracked poses."""
    o = np.array(object_pose, float)
    rest = np.array(rest, bool)
    if table_height is None:
        return o, rest
    for a, b in runs(rest):
        pose = support_pose(
            mean_pose(o[a:b]),
            vertices,
            com_local,
            table_height,
            1e-3 * cfg["rest_support_mm"],
            1e-3 * cfg["rest_support_inset_mm"],
            np.radians(cfg["rest_max_tilt_deg"]),
            np.radians(cfg["rest_tilt_step_deg"]),
            carried,
        )
        if pose is None:
            rest[a:b] = False
        else:
            o[a:b] = pose
    return o, rest


def fade_out(
    before: np.ndarray, after: np.ndarray, fixed: np.ndarray, ok: np.ndarray, frames: int
) -> np.ndarray:
    """Poses (T, 7) that are ``after`` on the ``fixed`` frames and ``before`` elsewhere, with each
    fixed run's correction (after against before: a translation and a rotation) fading out
    linearly over ``frames`` frames on either side, inside runs of ``ok`` frames: no step where a
    held rest pose meets the tracked motion, and the motion itself untouched farther out (a
    second low-pass over the whole motion, as before, cost its accuracy)."""
    out = np.array(before, float)
    fixed = np.asarray(fixed, bool)
    out[fixed] = after[fixed]
    if frames < 1 or not fixed.any():
        return out
    d_pos = after[:, :3] - before[:, :3]
    d_rot = geometry.quat_to_rotvec(geometry.quat_mul(after[:, 3:], geometry.quat_conj(before[:, 3:])))
    for a, b in runs(ok):
        idx = np.flatnonzero(fixed[a:b]) + a
        if idx.size == 0:
            continue
        t = np.arange(a, b)
        nearest = idx[np.abs(t[:, None] - idx[None]).argmin(axis=1)]
        w = np.clip(1.0 - np.abs(t - nearest) / (frames + 1.0), 0.0, 1.0)
        free = ~fixed[a:b] & (w > 0)
        tf, nf = t[free], nearest[free]
        out[tf, :3] = before[tf, :3] + w[free, None] * d_pos[nf]
        dq = geometry.rotvec_to_quat(w[free, None] * d_rot[nf])
        out[tf, 3:] = geometry.quat_mul(dq, before[tf, 3:])
    return out


def finger_depth(
    probe: ContactProbe, hand_pose: np.ndarray, object_pose: np.ndarray, sdf: MeshSDF | None = None
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """(T, 5) how deep each finger's three capsules reach into the object's collision model (m;
    negative: the gap; -inf: farther than the probe's margin). MuJoCo's own collision distances,
    so a finger closed to depth d >= 0 is a contact of the simulation and of the metrics. With
    ``sdf`` (the visual mesh), also (T, 5) the visual mesh's depth at the same contacts' hand
    points (what the penetration metric measures)."""
    T = len(hand_pose)
    out = np.full((T, 5), -np.inf)
    con = probe.contacts(hand_pose, object_pose)
    hand_c = con.hand_body > 0  # phalanges (body 0 is the palm, -1 the table)
    finger = (con.hand_body[hand_c] - 1) // 3
    np.maximum.at(out, (con.frame[hand_c], finger), -con.dist[hand_c])
    if sdf is None:
        return out
    vis = np.full((T, 5), -np.inf)
    frames = con.frame[hand_c]
    depth = sdf.depth(points_in_object_frame(con.hand_point[hand_c], object_pose[frames]))
    np.maximum.at(vis, (frames, finger), depth)
    return out, vis


def finger_table_depth(hand_pose: np.ndarray, table_height: float | None) -> np.ndarray:
    """(T, 5) how deep each finger's capsules reach below the table top (m; negative: the
    clearance; -inf without a table). The tracker's fingers of a hand reaching down to a low
    object go through the table where the true hand never does; a PD reference there props the
    simulated hand up on its fingertips, its wrist above the reference by the depth."""
    T = len(hand_pose)
    if table_height is None:
        return np.full((T, 5), -np.inf)
    k = hand.kinematics()
    a, b, r = k.capsules_world(k.forward(hand_pose))
    depth = table_height - (np.minimum(a[..., 2], b[..., 2]) - r)  # (T, C)
    out = np.full((T, 5), -np.inf)
    finger = (k.capsule_body - 1) // 3  # body 0 is the palm
    for f in range(5):
        on = finger == f
        if on.any():
            out[:, f] = depth[:, on].max(axis=1)
    return out


def curl(hand_pose: np.ndarray, amount: np.ndarray, lift_max: float = np.inf) -> np.ndarray:
    """Per finger, ``amount`` (T, 5) rad > 0 closes: added to its three flexion joints (MCP
    flexion, PIP, DIP); < 0 lifts: the MCP flexion opens by it and the PIP closes by as much, so
    the two distal phalanges keep their direction and move out with the PIP joint. Opening all
    three joints instead swings the fingertip by the whole finger's length for a contact near its
    base (a proximal phalanx in the surface), far from where the tracker saw it. Past
    ``lift_max`` the rest of the amount opens all three joints: where lifting as far as allowed
    leaves the finger deep in the object (the banana's tracked thumb 5-15 mm inside it while the
    hand reaches for it), the whole opening is what gets it out. Clipped to the joint ranges."""
    h = np.array(hand_pose, float)
    a = np.asarray(amount, float)
    close, lift = np.maximum(a, 0.0), np.maximum(np.minimum(a, 0.0), -lift_max)
    extend = np.minimum(a + lift_max, 0.0)
    for f in range(5):
        mcp, pip, dip = 6 + 4 * f + np.arange(1, 4)
        h[:, [mcp, pip, dip]] += close[:, f, None] + extend[:, f, None]
        h[:, mcp] += lift[:, f]
        h[:, pip] -= lift[:, f]
    return hand.clip_to_ranges(h)


def _first_crossing(depth_grid, grid, order, target, mask, out) -> np.ndarray:
    """Where ``mask`` (T, F): along grid indices ``order`` (from zero outwards) the first curl
    whose depth reaches ``target`` (depth >= target), linearly interpolated, written into ``out``;
    returns where one was found."""
    target = np.broadcast_to(target, mask.shape)
    reach = depth_grid[order] >= target  # (P, T, F)
    has = reach.any(axis=0) & mask
    k = np.maximum(np.argmax(reach, axis=0), 1)
    i1, i0 = order[k], order[k - 1]
    tt, ff = np.nonzero(has)
    a, b = depth_grid[i0[tt, ff], tt, ff], depth_grid[i1[tt, ff], tt, ff]
    frac = np.clip((target[tt, ff] - a) / np.where(b > a, b - a, 1.0), 0.0, 1.0)
    out[tt, ff] = grid[i0[tt, ff]] + frac * (grid[i1[tt, ff]] - grid[i0[tt, ff]])
    return has


def solve_curl(
    depth_grid: np.ndarray, grid: np.ndarray, target, close: np.ndarray, slack: float = 0.0
) -> np.ndarray:
    """Per (frame, finger) the curl of ``grid`` (G,) nearest to 0 that brings the finger's depth
    (``depth_grid`` (G, T, 5), at each curl) to ``target`` (m, scalar or (T, 5)): closing (curl
    > 0) where ``close`` (T, 5) and the finger is short of the target; opening (curl < 0)
    wherever it is deeper than ``target + slack`` (m), to that depth, or as far out as opening
    gets where it never gets there (a proximal phalanx resting in the surface); linear
    interpolation between grid points, 0 where closing cannot reach it."""
    G, T, F = depth_grid.shape
    zero = int(np.argmin(np.abs(grid)))
    d0 = depth_grid[zero]
    target = np.broadcast_to(np.asarray(target, float), (T, F))
    out = np.zeros((T, F))
    _first_crossing(depth_grid, grid, np.arange(zero, G), target, close & (d0 < target), out)
    # opening: the same search on the negated depths, towards negative curls
    deep = target + slack
    neg = np.arange(zero, -1, -1)
    found = _first_crossing(-depth_grid, grid, neg, -deep, d0 > deep, out)
    short = ~found & (d0 > deep)
    if short.any():
        # the least deep grid point (the one nearest zero among equals: argmin takes the first)
        best = neg[np.argmin(depth_grid[neg] + 1e-9 * np.arange(len(neg))[:, None, None], axis=0)]
        tt, ff = np.nonzero(short)
        out[tt, ff] = np.where(depth_grid[best[tt, ff], tt, ff] < d0[tt, ff] - 1e-4, grid[best[tt, ff]], 0.0)
    return out


# ------------------------------------------------------------------------------------- stage
def correct_motion(
    hand_pose: np.ndarray,
    object_pose: np.ndarray,
    fps: float,
    object_xml: str | os.PathLike,
    *,
    table_height: float | None,
    lost: np.ndarray | None = None,
    cfg: dict | None = None,
    mesh_surface: tuple[np.ndarray, np.ndarray] | None = None,
    visual_mesh=None,
) -> dict[str, np.ndarray]:
    """The heuristic correction of one kinematic sequence (module docstring) -> heuristic.npz
    arrays (without fps / lost / world_from_camera). ``mesh_surface``: two independent samples of
    the object's surface (object frame), for ``revolution_axis``; None: no axis is sought.
    ``visual_mesh`` (trimesh, object frame): the closed fingers of the method's own output stop at
    its surface (``surface_depth_mm``); None: at ``pad_depth_mm`` into the collision model."""
    c = settings(cfg)
    T = len(hand_pose)
    # distances out to close_mm (the closing search), contacts at the metric's margin (the forces)
    probe = ContactProbe(object_xml, table_height, 1e-3 * max(c["close_mm"], c["contact_margin_mm"]) + 0.005)
    contact_probe = ContactProbe(object_xml, table_height, 1e-3 * c["contact_margin_mm"])
    ok = np.isfinite(hand_pose).all(axis=1) & np.isfinite(object_pose).all(axis=1)
    if lost is not None:
        ok &= ~np.asarray(lost, bool)
    h, o = smooth_motion(hand_pose, object_pose, ok, c["smooth_sigma_frames"])
    # rest on the table is decided and set with the collision model, which the simulation and
    # the metric's contacts use (the visual mesh's lowest vertex can sit mm below it)
    verts = probe.collision_vertices()
    axis = None
    if mesh_surface is not None:
        axis = revolution_axis(*mesh_surface, 1e-3 * c["revolution_tol_mm"])
        if axis is not None:
            log.info("body of revolution about %s (object frame): its spin is not motion", np.round(axis, 3))
    rest = rest_frames(
        o,
        verts,
        probe.com_local,
        fps,
        table_height,
        ok,
        1e-3 * c["rest_height_mm"],
        c["rest_speed"],
        c["rest_angular_speed"],
        axis,
        window=int(round(0.5 * c["rest_window_s"] * fps)),
    )
    if c["rest_trim_mm"] is not None:
        rest = trim_rest(o, rest, 1e-3 * c["rest_trim_mm"], np.radians(c["rest_trim_deg"]), axis)
    # a few frames of rest are not a rest: runs shorter than the smoothing window are motion
    for a, b in runs(rest):
        if b - a < max(3, int(4 * c["smooth_sigma_frames"])):
            rest[a:b] = False
    carried = None
    if table_height is not None:
        support = ContactProbe(object_xml, table_height, 1e-3 * c["rest_support_mm"])
        carried = lambda p: table_carries(support, p)  # noqa: E731
    held_still, rest = hold_rest(o, rest, verts, probe.com_local, table_height, c, carried=carried)
    # the step between a rest pose and the motion fades out over the smoothing's width
    o = fade_out(o, held_still, rest, ok, int(np.ceil(3 * c["smooth_sigma_frames"])))

    grid = np.linspace(-c["max_curl_rad"], c["max_curl_rad"], int(c["curl_steps"]))
    # past the lift's range, the whole opening (curl's lift_max), on the same step
    step = grid[1] - grid[0]
    beyond = np.arange(-c["max_curl_rad"] - step, -2 * c["max_curl_rad"] - 1e-9, -step)
    grid = np.sort(np.r_[grid, 0.0, beyond])
    grid = grid[np.r_[True, np.diff(grid) > 1e-12]]
    sdf = MeshSDF(visual_mesh) if visual_mesh is not None and c["surface_depth_mm"] is not None else None
    lift_max = c["max_curl_rad"]
    curled = [curl(h, np.full((T, 5), g), lift_max) for g in grid]
    depths = [finger_depth(probe, hc, o, sdf) for hc in curled]
    object_grid = np.stack([d[0] for d in depths] if sdf is not None else depths)
    object_grid = np.maximum(object_grid, -1.0)  # beyond the probe's margin: far (finite for the search)
    zero = int(np.argmin(np.abs(grid)))
    held = ok & ~rest
    close = held[:, None] & (object_grid[zero] > -1e-3 * c["close_mm"])
    # reference_table: the PD reference's search is bounded by the table too, a finger in it
    # opens until it is out (the slack that lets a grasp press into the object is not granted to
    # the table) and a closing one stops on it. Never for the method's own hand: opened out of
    # the table, the tracked finger lies farther from the truth (measured: docs/heuristic.md)
    reference_grid = object_grid
    if c["reference_table"] and table_height is not None:
        table_grid = np.stack([finger_table_depth(hc, table_height) for hc in curled])
        reference_grid = np.maximum(object_grid, table_grid + 1e-3 * c["open_slack_mm"])

    def solve(target, depth_grid: np.ndarray, hold: int = 0) -> np.ndarray:
        """The smoothed curls that bring the fingers to ``target`` (mm scalar, or m per (frame,
        finger)); an opening is first held ``hold`` frames either side."""
        amount = solve_curl(
            depth_grid,
            grid,
            1e-3 * target if np.isscalar(target) else target,
            close,
            1e-3 * c["open_slack_mm"],
        )
        amount[~ok] = 0.0
        for a, b in runs(ok):
            seg = amount[a:b]
            if hold > 0:
                seg = np.maximum(seg, 0.0) + minimum_filter1d(
                    np.minimum(seg, 0.0), 2 * hold + 1, axis=0, mode="nearest"
                )
            if c["curl_sigma_frames"] > 0:
                seg = gaussian_filter1d(seg, c["curl_sigma_frames"], axis=0, mode="nearest")
            amount[a:b] = seg
        return amount

    amount = solve(c["pad_depth_mm"], object_grid)
    if sdf is not None:
        # the method's own hand: pads at the visual surface, which lies outside the (shrunk,
        # convex) collision model by a local gap; the gap at the pad's contact from the curl just
        # found, the target kept within the metric's contact margin (a contact) and never deeper
        vis_grid = np.stack([d[1] for d in depths])
        at = np.abs(grid[:, None, None] - amount[None]).argmin(axis=0)
        tt, ff = np.indices(at.shape)
        gap = vis_grid[at, tt, ff] - object_grid[at, tt, ff]
        lo, hi = -1e-3 * c["contact_margin_mm"] + 3e-4, 1e-3 * c["pad_depth_mm"]
        target = np.where(np.isfinite(gap), np.clip(1e-3 * c["surface_depth_mm"] - gap, lo, hi), hi)
        amount = solve(target, object_grid)
    out_h = curl(h, amount, lift_max)
    # the PD reference: smoothed alone, the opening of one frame (a fingertip whose tracked path
    # cuts through an edge of the object) shrinks to a fraction, and the simulated finger catches
    # on the edge: openings are held over the smoothing's width
    hold = int(np.ceil(c["reference_open_hold_sigmas"] * c["curl_sigma_frames"]))
    ref_h = curl(h, solve(c["pad_depth_mm"] + c["squeeze_mm"], reference_grid, hold), lift_max)

    out = {
        "hand_pose": out_h,
        "object_pose": o,
        "reference_hand_pose": ref_h,
        "rest": rest,
        "closed": close & (amount > 0),
        "curl": amount,
    }
    out.update(contact_forces(contact_probe, out_h, o, fps))
    return out


def contact_forces(probe: ContactProbe, hand_pose: np.ndarray, object_pose: np.ndarray, fps: float) -> dict:
    """Contacts of the collision models at the poses and the surface contact model's forces
    (Newton-Euler with finite-difference accelerations; no E_rel): heuristic.npz's contact and
    wrench arrays."""
    T = len(object_pose)
    con = probe.contacts(hand_pose, object_pose)
    res, com, _, _ = probe.explain_motion(con, object_pose, fps)
    per = len(res.forces) // max(len(con), 1) if len(con) else 1
    force = res.forces.reshape(len(con), per, 3).sum(axis=1) if len(con) else np.zeros((0, 3))
    net_f = np.zeros((T, 3))
    net_t = np.zeros((T, 3))
    if len(res.forces):
        np.add.at(net_f, res.point_env, res.forces)
        np.add.at(net_t, res.point_env, np.cross(res.points - com[res.point_env], res.forces))
    return {
        "residual_force": res.f_res,
        "residual_torque": res.tau_res,
        "net_contact_force": net_f,
        "net_contact_torque": net_t,
        "contact_frame": con.frame.astype(np.int64),
        "contact_pos": con.pos,
        "contact_normal": con.normal,
        "contact_force": force,
        "contact_hand_body": con.hand_body.astype(np.int64),
    }


def heuristic_file(
    kinematic: str | os.PathLike,
    object_dir: str | os.PathLike,
    out: str | os.PathLike,
    *,
    table_height: float | None,
    **cfg,
) -> dict:
    """The heuristic stage: kinematic.npz + work/<obj>/object/ -> heuristic.npz (atomic)."""
    from hoic.refine.offline import read_kinematic

    kin = read_kinematic(kinematic)
    object_dir = Path(object_dir)
    xml = object_dir / "object.xml"
    if not xml.is_file():
        raise CaptureError([f"{xml}: object model not found (run the object stage)"])
    c = settings(cfg)
    t0 = time.perf_counter()
    fps = float(kin["fps"])
    surface = mesh = None
    if (object_dir / "mesh.obj").is_file():
        import trimesh

        mesh = trimesh.load(object_dir / "mesh.obj", force="mesh")
        surface = (mesh.sample(4000, seed=0), mesh.sample(4000, seed=1))
    arrays = correct_motion(
        kin["hand_pose"],
        kin["object_pose"],
        fps,
        xml,
        table_height=table_height,
        lost=kin.get("lost"),
        cfg=c,
        mesh_surface=surface,
        visual_mesh=mesh,
    )
    T = len(arrays["hand_pose"])
    arrays["fps"] = np.float64(fps)
    arrays["lost"] = np.asarray(kin.get("lost", np.zeros(T, bool)), bool)
    if "world_from_camera" in kin:
        arrays["world_from_camera"] = kin["world_from_camera"]
    save_npz(out, **arrays)
    summary = {
        "frames": T,
        "rest_frames": int(arrays["rest"].sum()),
        "closed_finger_frames": int(arrays["closed"].sum()),
        "mean_residual_force": float(np.linalg.norm(arrays["residual_force"], axis=1).mean()),
        "seconds": time.perf_counter() - t0,
    }
    log.info("%s: %s", out, summary)
    return summary
