"""Shape-generic grasp candidates: antipodal pad pairs on a closed mesh (any object, not only the
procedural shapes of ``grasps.py``, which this module does not replace).

A candidate is two contact points a jaw-like pair of pads (thumb against fingers) closes on along
one line: each point is the outermost surface along that line on its side (the pads come from
outside), the line lies inside the friction cone (half-angle atan(mu), mu = 1.0 as everywhere in
the project) of both inward normals, and the width is within the hand's span. With the object
resting in its mesh frame on a table at ``table_z`` (default: its lowest point), both contacts are
above the table by a clearance, and the approach is the most vertical direction perpendicular to
the closing line (from above). Ranking: alignment of the line to the normals, nearness of the
pair's midpoint to the centre of mass, verticality of the approach (equal weights)."""

from __future__ import annotations

import numpy as np
import trimesh

from hoic.synth.mesh_input import raycasting_scene

MU = 1.0
WIDTH_M = (0.02, 0.11)  # the hand's pad-to-pad span, thumb to fingers
CLEARANCE_M = 0.01  # a pad's half size: contacts lower than this above the table are not reachable
PAD_DEPTH_M = 0.02  # free space a pad needs behind its contact, along the closing line


def _cast(scene, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance to the first hit, inf if none; hit face index) of rays."""
    import open3d as o3d

    rays = np.hstack([origins, dirs]).astype(np.float32)
    r = scene.cast_rays(o3d.core.Tensor(rays))
    return r["t_hit"].numpy().astype(float), r["primitive_ids"].numpy().astype(np.int64)


def _cone_directions(axis: np.ndarray, half_angle: float, rng: np.random.Generator) -> np.ndarray:
    """One random unit vector per row of ``axis`` within ``half_angle`` of it (uniform in angle)."""
    helper = np.where(np.abs(axis[:, [0]]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axis, u)
    phi = rng.uniform(0, 2 * np.pi, len(axis))[:, None]
    theta = rng.uniform(0, half_angle, len(axis))[:, None]
    return np.cos(theta) * axis + np.sin(theta) * (np.cos(phi) * u + np.sin(phi) * v)


def antipodal_pairs(
    mesh: trimesh.Trimesh,
    samples: int = 2000,
    mu: float = MU,
    width_m: tuple[float, float] = WIDTH_M,
    table_z: float | None = None,
    clearance_m: float = CLEARANCE_M,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Antipodal pad pairs of a closed mesh (metres, mesh frame), best first. Returns arrays:
    ``p1``, ``p2`` (n, 3) contacts, ``n1``, ``n2`` (n, 3) outward normals, ``axis`` (n, 3) unit
    closing line p1 -> p2, ``width`` (n,), ``approach`` (n, 3) unit direction the hand moves in,
    ``midpoint`` (n, 3), ``quality`` (n,) in [0, 1] and its terms ``alignment``, ``centre``,
    ``vertical``."""
    rng = np.random.default_rng(seed)
    cos_cone = np.cos(np.arctan(mu))
    p1, fid = mesh.sample(samples, return_index=True, seed=seed)
    n1 = mesh.face_normals[fid]
    d = _cone_directions(-n1, np.arctan(mu), rng)
    scene = raycasting_scene(mesh)
    wmax = width_m[1]
    # the far contact: the outermost surface along d within the span, seen from beyond it
    t, f2 = _cast(scene, p1 + d * wmax, -d)
    ok = np.isfinite(t)
    width = np.where(ok, wmax - t, 0.0)
    p2 = p1 + d * width[:, None]
    n2 = mesh.face_normals[np.where(ok, f2, 0)]
    cos1 = np.einsum("ij,ij->i", d, -n1)
    cos2 = np.einsum("ij,ij->i", -d, -n2)
    ok &= (width >= width_m[0]) & (cos2 >= cos_cone) & (cos1 >= cos_cone)
    # free space behind each pad along the line (the pad comes from outside)
    eps = 1e-5
    t_back1, _ = _cast(scene, p1 - d * eps, -d)
    t_back2, _ = _cast(scene, p2 + d * eps, d)
    ok &= (t_back1 > PAD_DEPTH_M) & (t_back2 > PAD_DEPTH_M)
    floor = mesh.bounds[0, 2] if table_z is None else table_z
    ok &= (p1[:, 2] >= floor + clearance_m) & (p2[:, 2] >= floor + clearance_m)

    p1, p2, n1, n2, d, width = p1[ok], p2[ok], n1[ok], n2[ok], d[ok], width[ok]
    cos1, cos2 = cos1[ok], cos2[ok]
    up = np.array([0.0, 0.0, 1.0])
    perp = up - (d @ up)[:, None] * d
    norm = np.linalg.norm(perp, axis=1, keepdims=True)
    horizontal = np.cross(d, up) if len(d) else np.zeros((0, 3))
    fallback = np.cross(horizontal, d)  # a vertical line: approach from the side
    approach = np.where(norm > 1e-6, -perp / np.maximum(norm, 1e-12), fallback)
    approach /= np.maximum(np.linalg.norm(approach, axis=1, keepdims=True), 1e-12)
    mid = 0.5 * (p1 + p2)
    com = mesh.center_mass
    alignment = (np.minimum(cos1, cos2) - cos_cone) / (1 - cos_cone)
    centre = np.clip(1 - np.linalg.norm(mid - com, axis=1) / (0.5 * np.max(mesh.extents)), 0, 1)
    vertical = np.clip(-approach[:, 2], 0, 1)
    quality = (alignment + centre + vertical) / 3
    order = np.argsort(-quality, kind="stable")
    out = {
        "p1": p1,
        "p2": p2,
        "n1": n1,
        "n2": n2,
        "axis": d,
        "width": width,
        "approach": approach,
        "midpoint": mid,
        "quality": quality,
        "alignment": alignment,
        "centre": centre,
        "vertical": vertical,
    }
    return {k: v[order] for k, v in out.items()}
