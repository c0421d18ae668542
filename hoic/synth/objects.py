"""Procedural demo objects at the paper's scale (box, bottle, banana), generated, not scanned; and
the true mesh of a ``synth.objects`` entry (``write_true_mesh``: a procedural shape, or the user's
mesh file repaired by hoic/synth/mesh_input.py).

Each mesh is watertight, in metres, with its bounding-box centre at the origin (the canonical
object frame). Sizes are those of the paper's scanned objects: box 39 x 61 x 106 mm, bottle 65 x 67 x 131 mm,
banana 41 x 73 x 191 mm (x, y, z extents of the axis-aligned bounding box).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from hoic import atomic


def box(extents_mm: tuple[float, float, float]) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=np.asarray(extents_mm, float) * 1e-3)


def _fit_extents(mesh: trimesh.Trimesh, extents_mm) -> trimesh.Trimesh:
    mesh = mesh.copy()
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    S = np.eye(4)
    S[:3, :3] = np.diag(np.asarray(extents_mm, float) * 1e-3 / mesh.extents)
    mesh.apply_transform(S)
    return mesh


def bottle(extents_mm: tuple[float, float, float], sections: int = 48) -> trimesh.Trimesh:
    """Revolved bottle profile (body, shoulder, neck, cap) along +z, scaled to ``extents_mm``."""
    # (radius, height) profile in units of the body radius / total height, bottom to top
    prof = np.array(
        [
            [0.0, 0.0],
            [0.92, 0.0],
            [1.0, 0.03],
            [1.0, 0.62],
            [0.93, 0.70],
            [0.62, 0.79],
            [0.40, 0.84],
            [0.40, 0.90],
            [0.46, 0.90],
            [0.46, 1.0],
            [0.0, 1.0],
        ]
    )
    mesh = trimesh.creation.revolve(prof, sections=sections)
    return _fit_extents(mesh, extents_mm)


def banana(extents_mm: tuple[float, float, float], stations: int = 48, ring: int = 20) -> trimesh.Trimesh:
    """A curved, tapered tube along +z (bend towards +y), closed with end points; scaled to extents."""
    s = np.linspace(0.0, 1.0, stations)
    bend = 0.55  # rad of arc spanned by the centre line
    ang = (s - 0.5) * bend
    R = 1.0 / bend
    centre = np.stack([np.zeros_like(s), R * (1 - np.cos(ang)), R * np.sin(ang)], axis=1)
    radius = 0.08 * (0.25 + 0.75 * np.sin(np.pi * s) ** 0.6)
    tangent = np.stack([np.zeros_like(s), np.sin(ang), np.cos(ang)], axis=1)
    normal = np.stack([np.zeros_like(s), np.cos(ang), -np.sin(ang)], axis=1)
    binormal = np.cross(tangent, normal)
    phi = np.linspace(0, 2 * np.pi, ring, endpoint=False)
    verts = (
        centre[:, None, :]
        + radius[:, None, None]
        * (
            np.cos(phi)[None, :, None] * normal[:, None, :]
            + np.sin(phi)[None, :, None] * binormal[:, None, :]
        )
    ).reshape(-1, 3)
    faces = []
    for i in range(stations - 1):
        for j in range(ring):
            a, b = i * ring + j, i * ring + (j + 1) % ring
            c, d = a + ring, b + ring
            faces += [[a, c, b], [b, c, d]]
    tip0 = len(verts)
    tip1 = tip0 + 1
    verts = np.vstack([verts, centre[0] - tangent[0] * radius[0], centre[-1] + tangent[-1] * radius[-1]])
    last = (stations - 1) * ring
    for j in range(ring):
        faces.append([tip0, j, (j + 1) % ring])
        faces.append([tip1, last + (j + 1) % ring, last + j])
    mesh = trimesh.Trimesh(verts, np.array(faces), process=True)
    trimesh.repair.fix_normals(mesh)
    return _fit_extents(mesh, extents_mm)


SHAPES = {"box": box, "bottle": bottle, "banana": banana}


def make_mesh(kind: str, extents_mm) -> trimesh.Trimesh:
    if kind not in SHAPES:
        raise ValueError(f"unknown demo shape {kind!r}; known: {sorted(SHAPES)}")
    mesh = SHAPES[kind](tuple(extents_mm))
    if not mesh.is_watertight:
        raise RuntimeError(f"demo mesh {kind} is not watertight")
    return mesh


REPAIR_REPORT = "mesh_repair.json"


def write_true_mesh(out: str | os.PathLike, entry: dict) -> str:
    """Write the true mesh of a ``synth.objects`` entry to ``out`` (raw/<name>/mesh.obj), atomically.
    ``{shape, extents_mm}``: the procedural shape. ``{mesh, mesh_units}``: the mesh file beside
    ``out`` (``mesh`` is relative to the object folder), repaired into a closed simulation mesh, with
    the repair report (REPAIR_REPORT) written first, so a finished mesh.obj has its report. A
    procedural entry removes a stale report. Returns a one-line summary."""
    from hoic.capture import write_json

    out = Path(out)
    report_path = out.with_name(REPAIR_REPORT)
    if "mesh" in entry:
        from hoic.synth.mesh_input import mesh_from_file

        mesh, report = mesh_from_file(out.parent / entry["mesh"], entry["mesh_units"])
        write_json(report_path, report)
        dev = report["deviation_mm"]
        how = (
            f"{report['method']}, deviation mean {dev['mean']:.2f} / p95 {dev['p95']:.2f} / "
            f"max {dev['max']:.2f} mm"
        )
    else:
        mesh = make_mesh(entry["shape"], entry["extents_mm"])
        report_path.unlink(missing_ok=True)
        how = f"procedural {entry['shape']}"
    with atomic.atomic_path(out) as tmp:  # keeps the .obj suffix: trimesh picks the format by it
        mesh.export(tmp)
    return f"{out}: {len(mesh.faces)} faces, extents {mesh.extents} ({how})"
