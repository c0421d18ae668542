"""Test shapes for the mesh-file objects (hoic/synth/mesh_input.py), in millimetres, each with its
analytic volume (mm^3): a mug with a handle, a sphere, a cylinder lying on its side, an L-shaped
block and a noisy open-bottomed box scan. The venv has no boolean backend (no manifold3d, no
Blender), so a shape of several parts is the parts concatenated, overlapping: the repair's voxel
fill makes their union. Used by the tests of tests/synth/ and by ``benchmarks/synth.py --objects``
(``write_mesh_object`` lays one out as a user does for their own object)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
import yaml

# mug: cup of outer radius R, height H, wall T, floor B; handle a torus in the xz plane
MUG_R, MUG_H, MUG_T, MUG_B = 40.0, 95.0, 6.0, 8.0
HANDLE_MAJOR, HANDLE_MINOR = 22.0, 4.5
HANDLE_X = MUG_R - MUG_T / 2 + HANDLE_MAJOR  # the handle's tube centre line dips into the wall
HANDLE_Z = MUG_H / 2
SECTIONS = 64


def _polygon_factor(n: int) -> float:
    """Area of a regular n-gon inscribed in the unit circle over the circle's."""
    return n * np.sin(2 * np.pi / n) / (2 * np.pi)


def _in_cup(p: np.ndarray) -> np.ndarray:
    r = np.hypot(p[:, 0], p[:, 1])
    solid = (r <= MUG_R) & (p[:, 2] >= 0) & (p[:, 2] <= MUG_H)
    cavity = (r < MUG_R - MUG_T) & (p[:, 2] > MUG_B)
    return solid & ~cavity


def _in_handle(p: np.ndarray) -> np.ndarray:
    q = np.hypot(p[:, 0] - HANDLE_X, p[:, 2] - HANDLE_Z) - HANDLE_MAJOR
    return q**2 + p[:, 1] ** 2 <= HANDLE_MINOR**2


def mug() -> tuple[trimesh.Trimesh, float]:
    """A cup (revolved profile) and a torus handle, concatenated. Volume: the cup's and the torus's
    analytic volumes less their overlap, the overlap integrated by Monte Carlo over the torus's box
    with the analytic indicators (standard error well under 0.1 % of the mug's volume)."""
    prof = np.array(
        [[0, 0], [MUG_R, 0], [MUG_R, MUG_H], [MUG_R - MUG_T, MUG_H], [MUG_R - MUG_T, MUG_B], [0, MUG_B]]
    )
    cup = trimesh.creation.revolve(prof, sections=SECTIONS)
    tf = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
    tf[:3, 3] = [HANDLE_X, 0, HANDLE_Z]
    handle = trimesh.creation.torus(HANDLE_MAJOR, HANDLE_MINOR, 48, 24, transform=tf)
    a = HANDLE_MAJOR + HANDLE_MINOR
    lo = np.array([HANDLE_X - a, -HANDLE_MINOR, HANDLE_Z - a])
    hi = np.array([HANDLE_X + a, HANDLE_MINOR, HANDLE_Z + a])
    p = lo + (hi - lo) * np.random.default_rng(0).random((400_000, 3))
    overlap = np.prod(hi - lo) * np.mean(_in_cup(p) & _in_handle(p))
    v_cup = np.pi * MUG_R**2 * MUG_H - np.pi * (MUG_R - MUG_T) ** 2 * (MUG_H - MUG_B)
    v_handle = 2 * np.pi**2 * HANDLE_MAJOR * HANDLE_MINOR**2
    return trimesh.util.concatenate([cup, handle]), float(v_cup + v_handle - overlap)


SPHERE_R = 35.0


def sphere() -> tuple[trimesh.Trimesh, float]:
    return trimesh.creation.icosphere(subdivisions=3, radius=SPHERE_R), 4 / 3 * np.pi * SPHERE_R**3


CYL_R, CYL_L = 30.0, 100.0


def lying_cylinder() -> tuple[trimesh.Trimesh, float]:
    """A cylinder with its axis along x (lying on its side). Volume: the 64-gon prism's, exact."""
    tf = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0])
    m = trimesh.creation.cylinder(radius=CYL_R, height=CYL_L, sections=SECTIONS, transform=tf)
    return m, np.pi * CYL_R**2 * CYL_L * _polygon_factor(SECTIONS)


L_ARM, L_UP, L_T = 90.0, 70.0, 30.0  # arm length along x, upright height along z, thickness


def l_block() -> tuple[trimesh.Trimesh, float]:
    """An L: a bar along x and an upright at its end, overlapping in a T^3 cube, concatenated."""
    bar = trimesh.creation.box([L_ARM, L_T, L_T])
    bar.apply_translation([L_ARM / 2, 0, L_T / 2])
    upright = trimesh.creation.box([L_T, L_T, L_UP])
    upright.apply_translation([L_T / 2, 0, L_UP / 2])
    vol = L_ARM * L_T * L_T + L_T * L_T * L_UP - L_T**3
    return trimesh.util.concatenate([bar, upright]), vol


SCAN_EXT = (60.0, 45.0, 90.0)
SCAN_NOISE = 1.0  # mm, standard deviation per axis of the vertex noise


def open_scan() -> tuple[trimesh.Trimesh, float]:
    """A box scan: faces of about 3 mm, the bottom faces removed (the side the table hid), every
    vertex moved by Gaussian noise. Volume: the box's."""
    v, f = trimesh.remesh.subdivide_to_size(*_box_vf(SCAN_EXT), max_edge=3.0)
    m = trimesh.Trimesh(v, f, process=True)
    bottom = np.isclose(m.triangles_center[:, 2], -SCAN_EXT[2] / 2)
    m.update_faces(~bottom)
    m.remove_unreferenced_vertices()
    m.vertices = m.vertices + np.random.default_rng(1).normal(0.0, SCAN_NOISE, m.vertices.shape)
    return m, float(np.prod(SCAN_EXT))


def _box_vf(ext):
    b = trimesh.creation.box(ext)
    return np.asarray(b.vertices), np.asarray(b.faces)


SHAPES = {
    "mug": mug,
    "sphere": sphere,
    "lying_cylinder": lying_cylinder,
    "l_block": l_block,
    "open_scan": open_scan,
}


MASS_KG = 0.05  # every shape: light, like the demo objects (21-50 g)
OBJECT_RGB = [60, 160, 80]  # green: far from the skin's chromaticity


def write_mesh_object(raw: str | Path, name: str, test_capture: str = "clip", mass: float = MASS_KG) -> dict:
    """raw/<name>/ as a user lays out their own object (README, "Your own object"): the shape as an
    STL in millimetres and an object.yaml naming the true mesh ``mesh.obj`` (which rule demo_mesh,
    ``hoic.synth.objects.write_true_mesh``, makes from the STL) and ``test_capture`` as its test
    capture. Returns the ``synth.objects`` entry (``{mesh, mesh_units}``)."""
    obj = Path(raw) / name
    obj.mkdir(parents=True, exist_ok=True)
    mesh, _ = SHAPES[name]()
    mesh.export(obj / f"{name}.stl")
    (obj / "object.yaml").write_text(
        yaml.safe_dump(
            {
                "name": name,
                "mass": float(mass),
                "mesh": "mesh.obj",
                "test_captures": [test_capture],
                "color_hints": {"object_rgb": OBJECT_RGB, "hand_rgb": [205, 155, 125]},
            }
        )
    )
    return {"mesh": f"{name}.stl", "mesh_units": "mm"}
