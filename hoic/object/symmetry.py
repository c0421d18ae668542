"""Rotation symmetries of a mesh (a box's half turns, a cylinder's turns about its axis), decided
to a stated tolerance: the evaluation takes a symmetric object's closest equivalent pose
(``hoic.eval.metrics.object_pose_errors``), and the refit of the tracked poses keeps each fit in
the equivalent nearest its start (``hoic.tracking.refit``).
"""

from __future__ import annotations

import numpy as np
import trimesh


def cube_rotations() -> np.ndarray:
    """The 24 proper rotations that map the coordinate axes onto themselves (signed permutations)."""
    import itertools

    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            R = np.zeros((3, 3))
            R[range(3), perm] = signs
            if np.linalg.det(R) > 0:
                out.append(R)
    return np.array(out)


def axis_rotations(axis: int, step_deg: float) -> np.ndarray:
    """(K, 3, 3) turns of ``step_deg`` about coordinate axis ``axis``, from 0 (the identity)."""
    ang = np.radians(np.arange(0.0, 360.0, step_deg))
    c, s = np.cos(ang), np.sin(ang)
    i, j = [k for k in range(3) if k != axis]
    R = np.tile(np.eye(3), (len(ang), 1, 1))
    R[:, i, i], R[:, i, j], R[:, j, i], R[:, j, j] = c, -s, s, c
    return R


def shape_symmetries(
    mesh: trimesh.Trimesh, *, step_deg: float = 5.0, tol_mm: float = 0.5, n: int = 3000, seed: int = 0
) -> np.ndarray:
    """Rotations about the centre of mass that map the shape onto itself to ``tol_mm``, (K, 4, 4) in
    the mesh's own frame, identity first (``symmetry_group``'s rotations; a sphere: the identity
    alone, every rotation being one of its symmetries)."""
    return symmetry_group(mesh, step_deg=step_deg, tol_mm=tol_mm, n=n, seed=seed)[0]


def symmetry_group(
    mesh: trimesh.Trimesh,
    *,
    step_deg: float = 5.0,
    tol_mm: float = 0.5,
    n: int = 3000,
    seed: int = 0,
    any_rotation: bool = True,
) -> tuple[np.ndarray, bool]:
    """(rotations (K, 4, 4), any_rotation) of the shape's rotation symmetries about its centre of
    mass to ``tol_mm``, in the mesh's own frame, identity first. ``any_rotation``: the shape is a
    body of revolution about two principal axes, so every rotation maps it onto itself (two
    different continuous rotation symmetries generate all rotations: a sphere); the rotations are
    then the identity alone and the rotation of such a shape is undefined. ``any_rotation=False``
    skips that conclusion: the grid's rotations within ``tol_mm`` are returned as for any shape.

    Searched on a grid, in the principal frame: the 24 axis-permuting rotations, each composed with
    turns of ``step_deg`` about every principal axis. A candidate's discrepancy is the mean distance
    of the turned surface samples to the surface, less the unturned one's (the sampling floor).
    A principal axis about which every turn has a discrepancy within ``tol_mm`` is an axis of
    revolution (every turn about it is a symmetry, to half a step). Any other candidate is a
    symmetry when its discrepancy is within ``tol_mm`` *and* it is a minimum: no grid neighbour
    (one step about a principal axis that is not of revolution) is better. A scan that is not
    exactly symmetric matches itself flipped to about its noise, which a tolerance tied to the
    mesh's accuracy accepts, while the turns a few degrees beside a symmetry - real rotation errors
    with discrepancies of the same size - lie on its slope, not at a minimum (as BOP's discrete
    symmetries, decided at a stated tolerance).
    Hand-written because no library at hand (trimesh, open3d) finds a mesh's rotation symmetries.
    """
    from scipy.spatial import cKDTree

    to_principal = np.asarray(mesh.principal_inertia_transform, float)  # mesh frame -> principal
    ref, _ = trimesh.sample.sample_surface(mesh, 20 * n, seed=seed)
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed + 1)
    ref = trimesh.transform_points(np.asarray(ref), to_principal)
    pts = trimesh.transform_points(np.asarray(pts), to_principal)
    tree = cKDTree(ref)
    turns = np.concatenate([axis_rotations(a, step_deg) for a in range(3)])
    cands = (cube_rotations()[:, None] @ turns[None]).reshape(-1, 3, 3)
    floor = tree.query(pts)[0].mean()
    # the composition visits many rotations more than once: one of each
    _, first = np.unique(np.round(cands.reshape(len(cands), 9), 6), axis=0, return_index=True)
    cands = cands[np.sort(first)]
    tol = 1e-3 * tol_mm
    noise = 2e-5  # m: a mean over n samples varies by ~(distance spread) / sqrt(n), well below this

    def discrepancy(R, samples=pts):
        return tree.query(samples @ R.T)[0].mean() - floor

    revolution = [all(discrepancy(R) <= tol for R in axis_rotations(a, step_deg)) for a in range(3)]
    if any_rotation and sum(revolution) >= 2:
        return np.eye(4)[None], True
    # a coarse pass on a tenth of the samples rejects most candidates cheaply
    few = pts[: max(n // 10, 50)]
    coarse = [R for R in cands if discrepancy(R, few) <= 3.0 * tol]
    # a symmetry is a minimum: no grid neighbour about an axis that is not one of revolution does
    # better (at a tolerance where every axis is one, as a lying cylinder at 15 mm, none is checked)
    around = [axis_rotations(a, step_deg)[[1, -1]] for a in range(3) if not revolution[a]]
    steps = np.concatenate(around) if around else np.zeros((0, 3, 3))
    keep = []
    for R in coarse:
        e = discrepancy(R)
        if e <= tol and all(discrepancy(S @ R) >= e - noise for S in steps):
            keep.append(R)
    out = [np.eye(4)]
    back = np.linalg.inv(to_principal)
    for R in keep:
        if np.allclose(R, np.eye(3), atol=1e-9):
            continue
        S = np.eye(4)
        S[:3, :3] = R
        out.append(back @ S @ to_principal)
    return np.array(out), False
