"""A mesh file as a synthetic object (config ``synth.objects.<name>: {mesh, mesh_units}``): the user's
mesh or scan, loaded, scaled to metres, centred and repaired into a closed simulation mesh, which is
then the object's true mesh (rule ``demo_mesh`` writes it to ``raw/<name>/mesh.obj``).

Repair (``repair``): a mesh that is one closed, consistently oriented body is kept (faces turned
outwards if it is inside out). Otherwise its holes are filled (``trimesh.repair.fill_holes``, holes
of a few edges); when that leaves it open, or it is several bodies (a union of parts concatenated),
it is remade from a voxel fill (``voxel_fill``): a signed distance field on a grid whose pitch is a
fixed fraction of the object's size, the sign from ray votes through each body (an open scan's hole
is closed where most rays see the surface), marching cubes (open3d), Taubin smoothing. A mesh over
the face budget is decimated (open3d quadric decimation) when the result stays closed.

The repair's deviation from the input (``deviation_mm``) is measured both ways: input surface to
repaired surface and back; a filled hole shows as the repaired surface far from any input.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from hoic.capture import CaptureError
from hoic.object.model import MESH_UNITS, check_mesh
from hoic.tracking.reconstruction import decimate as quadric_decimation

UNITS = MESH_UNITS
FORMATS = (".obj", ".stl", ".ply")
MAX_FACES = (
    20000  # the true mesh: rendering and evaluation; the simulator's CoACD parts of it are slow at this size
)
VOXELS = 64  # voxels across the largest extent: a 100 mm object at about 1.6 mm
VOTE_RAYS = 15  # odd: majority of ray parities decides inside / outside
SAMPLES = 20000  # surface samples per direction of the deviation


@dataclass(frozen=True)
class RepairedMesh:
    """The closed simulation mesh (metres, bounding-box centre at the origin) and what was done."""

    mesh: trimesh.Trimesh
    method: str
    watertight_before: bool
    deviation_mm: dict
    voxel_pitch_mm: float | None = None
    notes: list[str] = field(default_factory=list)


def load_mesh_file(path: str | os.PathLike, units: str) -> trimesh.Trimesh:
    """The mesh of ``path`` in metres (``hoic.object.model.check_mesh``: one triangle mesh, finite,
    hand-held, enclosing a volume), bounding-box centre at the origin. CaptureError naming the file
    when it cannot be a hand-held object."""
    path = Path(path)
    if units not in UNITS:
        raise CaptureError([f"{path}: unknown mesh_units {units!r} (one of {', '.join(UNITS)})"])
    if path.is_file() and path.suffix.lower() not in FORMATS:
        raise CaptureError(
            [f"{path}: not a mesh format read here ({path.suffix!r}; one of {', '.join(FORMATS)})"]
        )
    mesh, problems = check_mesh(path, units)
    if problems:
        raise CaptureError(problems)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


def is_closed_solid(mesh: trimesh.Trimesh) -> bool:
    """One watertight, consistently oriented body with its faces outwards."""
    return bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0 and _bodies(mesh) == 1)


def _bodies(mesh: trimesh.Trimesh) -> int:
    """Bodies connected through edges (parts that only share a vertex are two)."""
    return len(mesh.split(only_watertight=False))


def raycasting_scene(mesh: trimesh.Trimesh):
    """An open3d ray-casting scene of the mesh (ray counts, distances, signed distances)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)),
    )
    return scene


def _distance(scene, pts: np.ndarray) -> np.ndarray:
    import open3d as o3d

    return scene.compute_distance(o3d.core.Tensor(np.asarray(pts, np.float32))).numpy().astype(float)


def _directions(n: int) -> np.ndarray:
    """``n`` unit vectors spread evenly over the sphere (golden spiral), none along an axis."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k + 0.1
    r = np.sqrt(1 - z**2)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _occupancy(scene, pts: np.ndarray, rays: int = VOTE_RAYS) -> np.ndarray:
    """Inside by a majority of ray parities over ``rays`` directions spread over the sphere. For an
    open surface this is inside where it covers more than half the directions (a winding number
    over one half), so a hole is closed across rather than leaking."""
    import open3d as o3d

    pts = np.asarray(pts, np.float32)
    odd = np.zeros(len(pts), int)
    for d in _directions(rays).astype(np.float32):
        r = np.hstack([pts, np.broadcast_to(d, pts.shape)])
        odd += scene.count_intersections(o3d.core.Tensor(r)).numpy() % 2
    return odd * 2 > rays


def _largest_body(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    bodies = mesh.split(only_watertight=False)
    if len(bodies) <= 1:
        return mesh
    return max(bodies, key=lambda b: b.area)


def voxel_fill(mesh: trimesh.Trimesh, voxels: int = VOXELS) -> tuple[trimesh.Trimesh, float]:
    """(closed mesh, pitch in m): marching cubes of a signed distance field on a grid of ``voxels``
    cells across the largest extent. Inside = inside any body of ``mesh`` (a ray-parity vote per
    body, so overlapping parts make their union and an open scan is closed where most directions
    see it); |distance| to the nearest triangle."""
    import open3d as o3d

    integ = o3d.pipelines.integration
    pitch = float(np.max(mesh.extents)) / voxels
    pad = 3  # empty cells around the object, so that the surface closes inside the grid
    res = int(np.ceil(np.max(mesh.extents) / pitch)) + 2 * pad
    origin = mesh.bounds.mean(axis=0) - 0.5 * res * pitch
    idx = np.arange(res)
    grid = np.stack(np.meshgrid(idx, idx, idx, indexing="ij"), axis=-1).reshape(-1, 3)
    pts = origin + (grid + 0.5) * pitch  # voxel centres, x-major as UniformTSDFVolume stores them
    inside = np.zeros(len(pts), bool)
    for body in mesh.split(only_watertight=False):
        if len(body.faces) >= 4:
            inside |= _occupancy(raycasting_scene(body), pts)
    trunc = 3 * pitch
    sdf = _distance(raycasting_scene(mesh), pts) * np.where(inside, -1.0, 1.0)  # open3d: negative inside
    tsdf = np.clip(sdf / trunc, -1.0, 1.0)
    vol = integ.UniformTSDFVolume(res * pitch, res, trunc, integ.TSDFVolumeColorType.NoColor, origin)
    vol.inject_volume_tsdf(o3d.utility.Vector2dVector(np.stack([tsdf, np.ones_like(tsdf)], axis=1)))
    mc = vol.extract_triangle_mesh()
    mc = mc.filter_smooth_taubin(number_of_iterations=10)  # voxel steps out, volume kept
    out = trimesh.Trimesh(np.asarray(mc.vertices), np.asarray(mc.triangles), process=True)
    out = _largest_body(out)  # stray vote errors far from the surface make specks
    trimesh.repair.fix_normals(out)
    return out, pitch


def decimate(mesh: trimesh.Trimesh, max_faces: int = MAX_FACES) -> trimesh.Trimesh | None:
    """Quadric decimation (the tracker's, ``hoic.tracking.reconstruction.decimate``) to
    ``max_faces``; None when the result is no closed solid."""
    out = quadric_decimation(mesh, max_faces).copy()
    if len(out.faces) == 0:
        return None
    trimesh.repair.fix_normals(out)
    return out if is_closed_solid(out) else None


def _outer_samples(mesh: trimesh.Trimesh, count: int, seed: int) -> np.ndarray:
    """Vertices and surface samples of ``mesh``, less those inside another of its closed bodies (a
    part's faces buried in the union of overlapping parts are no surface of the object)."""
    bodies = mesh.split(only_watertight=False)
    if len(bodies) < 2:
        return np.vstack([mesh.vertices, mesh.sample(count, seed=seed)])
    total = sum(b.area for b in bodies)
    scenes = [raycasting_scene(b) if b.is_watertight else None for b in bodies]
    out = []
    for i, b in enumerate(bodies):
        pts = np.vstack([b.vertices, b.sample(max(int(count * b.area / total), 1), seed=seed + i)])
        keep = np.ones(len(pts), bool)
        for j, sc in enumerate(scenes):
            if j != i and sc is not None:
                keep &= ~_occupancy(sc, pts)
        out.append(pts[keep])
    return np.vstack(out)


def deviation_mm(
    source: trimesh.Trimesh, repaired: trimesh.Trimesh, samples: int = SAMPLES, seed: int = 0
) -> dict:
    """Distances (mm) between the input and the repaired surface, both ways: input vertices and
    samples to the repaired surface, repaired vertices and samples to the input surface. ``mean``,
    ``p95``, ``max`` over both sets together, and each direction's mean and max."""
    a = _distance(raycasting_scene(repaired), _outer_samples(source, samples, seed)) * 1e3
    b = (
        _distance(
            raycasting_scene(source), np.vstack([repaired.vertices, repaired.sample(samples, seed=seed)])
        )
        * 1e3
    )
    both = np.concatenate([a, b])
    r = lambda x: round(float(x), 3)  # noqa: E731
    return {
        "mean": r(both.mean()),
        "p95": r(np.quantile(both, 0.95)),
        "max": r(both.max()),
        "input_to_repaired_mean": r(a.mean()),
        "input_to_repaired_max": r(a.max()),
        "repaired_to_input_mean": r(b.mean()),
        "repaired_to_input_max": r(b.max()),
    }


def repair(mesh: trimesh.Trimesh, max_faces: int = MAX_FACES, voxels: int = VOXELS) -> RepairedMesh:
    """The closed simulation mesh of a loaded mesh (``load_mesh_file``); see the module's text.
    The result's bounding-box centre is moved to the origin; the deviation is measured before."""
    watertight = bool(mesh.is_watertight)
    pitch = None
    notes = []
    out = None
    bodies = _bodies(mesh)
    if watertight and mesh.is_winding_consistent and bodies == 1:
        out = mesh.copy()
        method = "kept"
        if out.volume < 0:
            out.invert()
            method = "kept, faces turned outwards"
    elif bodies == 1:
        filled = mesh.copy()
        trimesh.repair.fill_holes(filled)
        trimesh.repair.fix_normals(filled)
        if is_closed_solid(filled):
            out, method = filled, "hole fill"
    if out is None:
        out, pitch = voxel_fill(mesh, voxels)
        method = "voxel fill"
        if bodies > 1:
            notes.append(f"{bodies} bodies in the input: their union")
    if not is_closed_solid(out):
        raise CaptureError([f"mesh repair ({method}) gave no closed solid"])
    if len(out.faces) > max_faces:
        dec = decimate(out, max_faces)
        if dec is None:
            notes.append(f"decimation to {max_faces} faces broke the closed surface: not decimated")
        else:
            out, method = dec, f"{method}, decimated"
    dev = deviation_mm(mesh, out)
    out.apply_translation(-out.bounds.mean(axis=0))
    return RepairedMesh(out, method, watertight, dev, None if pitch is None else round(pitch * 1e3, 3), notes)


def mesh_from_file(
    path: str | os.PathLike, units: str, max_faces: int = MAX_FACES, voxels: int = VOXELS
) -> tuple[trimesh.Trimesh, dict]:
    """(closed simulation mesh, repair report) of a mesh file: ``load_mesh_file`` then ``repair``.
    The report has the units, input and output face counts, whether the input was watertight, the
    method and the deviation (mm). CaptureError naming the file on bad input."""
    mesh = load_mesh_file(path, units)
    try:
        rep = repair(mesh, max_faces=max_faces, voxels=voxels)
    except CaptureError as e:
        raise CaptureError([f"{path}: {p}" for p in e.problems]) from None
    report = {
        "source": Path(path).name,
        "units": units,
        "input_faces": int(len(mesh.faces)),
        "output_faces": int(len(rep.mesh.faces)),
        "watertight_before": rep.watertight_before,
        "method": rep.method,
        "voxel_pitch_mm": rep.voxel_pitch_mm,
        "deviation_mm": rep.deviation_mm,
        "volume_cm3": round(float(rep.mesh.volume) * 1e6, 3),
        "notes": rep.notes,
    }
    return rep.mesh, report
