"""A mesh file as a synthetic object (hoic/synth/mesh_input.py, synth.objects.<name>: {mesh,
mesh_units}): the test shapes (shapes.py) in several formats and units become closed meshes of
their volume, the repair's deviation tells a clean shape from a scan with a hole, bad input is one
error naming the file, and the config schema takes either form of an entry but not both."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
import trimesh

from hoic import config as config_mod
from hoic.capture import CaptureError
from hoic.synth import mesh_input
from hoic.synth.objects import REPAIR_REPORT, make_mesh, write_true_mesh
from hoic.testing import shapes

ROOT = Path(__file__).resolve().parents[2]

# shape -> (file name, units): every format and unit is read somewhere
FILES = {
    "mug": ("mug.obj", "mm"),
    "sphere": ("sphere.stl", "cm"),
    "lying_cylinder": ("cylinder.ply", "m"),
    "l_block": ("l_block.obj", "mm"),
    "open_scan": ("scan.ply", "mm"),
}
SCALE_FROM_MM = {"mm": 1.0, "cm": 0.1, "m": 1e-3}


@pytest.fixture(scope="module")
def repaired(tmp_path_factory):
    """shape -> (repaired mesh, report, analytic volume mm^3, input mesh in mm), one repair each."""
    d = tmp_path_factory.mktemp("shapes")
    out = {}
    for name, (fname, units) in FILES.items():
        mesh_mm, vol = shapes.SHAPES[name]()
        m = mesh_mm.copy()
        m.apply_scale(SCALE_FROM_MM[units])
        m.export(d / fname)
        mesh, report = mesh_input.mesh_from_file(d / fname, units)
        out[name] = (mesh, report, vol, mesh_mm)
    return out


@pytest.mark.parametrize("name", list(FILES))
def test_closed_centred_within_budget(repaired, name):
    mesh, report, _, _ = repaired[name]
    assert mesh_input.is_closed_solid(mesh)
    assert np.allclose(mesh.bounds.mean(axis=0), 0, atol=1e-9)
    assert report["output_faces"] == len(mesh.faces) <= mesh_input.MAX_FACES
    # the mug's parts are closed each (watertight together); the L's boxes share corner vertices
    assert report["watertight_before"] == (name in ("sphere", "lying_cylinder", "mug"))


def test_volumes_of_kept_shapes(repaired):
    """Closed single-body shapes are kept as they are, so only the units scale them. The icosphere
    is inscribed in its sphere and contains the sphere through its face planes' nearest distance,
    which bounds its volume both ways; the cylinder's is the 64-gon prism's exactly."""
    for name in ("sphere", "lying_cylinder"):
        assert repaired[name][1]["method"] == "kept"
    sph = repaired["sphere"][0]
    r_in = np.min(np.abs(np.einsum("ij,ij->i", sph.face_normals, sph.triangles_center))) * 1e3
    v_sph = sph.volume * 1e9
    assert 4 / 3 * np.pi * r_in**3 <= v_sph <= repaired["sphere"][2]
    assert np.allclose(np.linalg.norm(sph.vertices, axis=1) * 1e3, shapes.SPHERE_R)
    cyl, _, v_cyl, _ = repaired["lying_cylinder"]
    assert cyl.volume * 1e9 == pytest.approx(v_cyl, rel=1e-6)  # PLY and STL store float32
    assert cyl.extents * 1e3 == pytest.approx([shapes.CYL_L, 2 * shapes.CYL_R, 2 * shapes.CYL_R], rel=1e-6)


@pytest.mark.parametrize(("name", "tol"), [("mug", 0.02), ("l_block", 0.02), ("open_scan", 0.03)])
def test_voxel_filled_volumes(repaired, name, tol):
    """Union shapes and the open scan are voxel-filled. Marching cubes of a distance field keeps flat
    and gently curved surface to a fraction of a pitch; the loss is at sharp edges, chamfered by about
    a pitch (edge length x pitch^2 / 2: about 1 % of the mug's and the L-block's volume). The scan's
    cap may sit up to a pitch off its bottom (bottom area x pitch: under 2 %), and its noise is zero
    mean. A dropped mug handle (5 % of the mug) or a filled cavity fails."""
    mesh, report, vol, _ = repaired[name]
    assert report["method"].startswith("voxel fill")
    assert mesh.volume * 1e9 == pytest.approx(vol, rel=tol)


def test_mug_keeps_handle_and_cavity(repaired):
    mesh = repaired["mug"][0]
    # the repaired mesh is re-centred: the input's bounding-box centre is its origin
    _, _, _, mug_mm = repaired["mug"]
    shift = -mug_mm.bounds.mean(axis=0)
    handle_far = np.array([shapes.HANDLE_X + shapes.HANDLE_MAJOR, 0, shapes.HANDLE_Z])
    handle_hole = np.array([shapes.HANDLE_X, 0, shapes.HANDLE_Z])
    cavity = np.array([0, 0, shapes.MUG_H / 2])
    wall = np.array([shapes.MUG_R - shapes.MUG_T / 2, 0, shapes.MUG_H / 4])
    pts = (np.stack([handle_far, wall, handle_hole, cavity]) + shift) * 1e-3
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)),
    )
    inside = scene.compute_occupancy(o3d.core.Tensor(pts.astype(np.float32)), nsamples=3).numpy()
    assert inside.tolist() == [1, 1, 0, 0]


def test_deviation_small_for_clean_shapes(repaired):
    """Kept shapes deviate by nothing; voxel-filled clean shapes by well under a pitch (p95), at
    most about a pitch (the chamfered edges)."""
    for name in ("sphere", "lying_cylinder"):
        assert repaired[name][1]["deviation_mm"]["max"] == 0
    for name in ("mug", "l_block"):
        rep = repaired[name][1]
        dev, pitch = rep["deviation_mm"], rep["voxel_pitch_mm"]
        assert dev["p95"] < pitch / 2 and dev["max"] < 1.5 * pitch and dev["mean"] < 0.1


def test_deviation_shows_the_scans_hole_and_noise(repaired):
    """The cap over the open bottom lies far from any scanned point (its middle is half the bottom's
    short side from the walls), and the smoothed surface does not follow the 1 mm vertex noise."""
    rep = repaired["open_scan"][1]
    dev = rep["deviation_mm"]
    half_short_side = min(shapes.SCAN_EXT[:2]) / 2
    assert 0.7 * half_short_side < dev["repaired_to_input_max"] < 1.1 * half_short_side
    assert dev["input_to_repaired_mean"] > 0.3 * shapes.SCAN_NOISE
    clean = repaired["l_block"][1]["deviation_mm"]
    assert dev["input_to_repaired_mean"] > 4 * clean["input_to_repaired_mean"]
    assert not rep["watertight_before"]


def _write(path: Path, mesh: trimesh.Trimesh) -> Path:
    mesh.export(path)
    return path


@pytest.mark.parametrize(
    ("case", "units", "says"),
    [
        ("missing", "mm", "missing"),
        ("units", "inch", "unknown mesh_units 'inch'"),
        ("format", "mm", "not a mesh format"),
        ("empty", "mm", "no triangles"),
        ("flat", "mm", "degenerate"),
        ("too_large", "m", "are the units right"),
        ("garbage", "mm", "not a readable ply mesh"),
    ],
)
def test_bad_input_is_one_error_naming_the_file(tmp_path, case, units, says):
    sphere_mm = shapes.sphere()[0]
    if case == "missing":
        path = tmp_path / "scan.obj"
    elif case == "format":
        path = tmp_path / "scan.xyz"
        path.write_text("0 0 0\n")
    elif case == "empty":
        path = tmp_path / "scan.obj"
        path.write_text("# nothing\nv 0 0 0\n")
    elif case == "flat":
        flat = trimesh.Trimesh([[0, 0, 0], [50, 0, 0], [0, 50, 0]], [[0, 1, 2]])
        path = _write(tmp_path / "scan.stl", flat)
    elif case == "too_large":
        path = _write(tmp_path / "scan.ply", sphere_mm)  # millimetre numbers read as metres
    else:
        path = tmp_path / "scan.ply"
        path.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n\x00\x01")
    with pytest.raises(CaptureError) as e:
        mesh_input.mesh_from_file(path, units)
    assert len(e.value.problems) == 1
    assert e.value.problems[0].startswith(f"{path}: ") and says in e.value.problems[0]


def test_write_true_mesh_of_both_entry_forms(tmp_path):
    obj = tmp_path / "mug"
    obj.mkdir()
    shapes.l_block()[0].export(obj / "scan.stl")
    out = obj / "mesh.obj"
    summary = write_true_mesh(out, {"mesh": "scan.stl", "mesh_units": "mm"})
    assert "voxel fill" in summary
    back = trimesh.load(out, force="mesh")
    assert back.is_watertight and np.allclose(back.bounds.mean(axis=0), 0, atol=1e-6)
    report = json.loads((obj / REPAIR_REPORT).read_text())
    keys = {"units", "input_faces", "output_faces", "watertight_before", "method", "deviation_mm"}
    assert keys <= set(report) and report["units"] == "mm"
    assert report["input_faces"] == 24 and report["output_faces"] == len(back.faces)
    assert sorted(p.name for p in obj.iterdir()) == ["mesh.obj", REPAIR_REPORT, "scan.stl"]  # no temporaries
    # a procedural entry: the shape as before, and no stale report
    write_true_mesh(out, {"shape": "box", "extents_mm": [39, 61, 106]})
    assert not (obj / REPAIR_REPORT).exists()
    ref = tmp_path / "ref.obj"
    make_mesh("box", [39, 61, 106]).export(ref)
    assert out.read_bytes() == ref.read_bytes()


def _objects(entry) -> dict:
    return {"synth": {"objects": {"thing": entry}}}


def test_schema_takes_either_form_not_both():
    # the project's entries stay valid
    objs = config_mod.load(ROOT / "config.yaml")["synth"]["objects"]
    assert {objs[k]["shape"] for k in ("box", "bottle", "banana")} == {"box", "bottle", "banana"}
    ok = config_mod.validate(_objects({"mesh": "scan/mug.stl", "mesh_units": "mm"}))
    # taken as written: no default of the other form filled in
    assert ok["synth"]["objects"]["thing"] == {"mesh": "scan/mug.stl", "mesh_units": "mm"}
    bad = [
        {"mesh": "mug.stl", "mesh_units": "mm", "shape": "box", "extents_mm": [1, 2, 3]},
        {"mesh": "mug.stl", "mesh_units": "mm", "extents_mm": [1, 2, 3]},
        {"mesh": "mug.stl"},  # units are required: a scan's numbers say nothing of them
        {"mesh": "mug.stl", "mesh_units": "inch"},
        {"mesh": "../box/mug.stl", "mesh_units": "mm"},  # outside the object's folder
        {"mesh": "/data/mug.stl", "mesh_units": "mm"},
        {"mesh": "mesh.obj", "mesh_units": "mm"},  # the rule's output
        {"mesh": "mug.fbx", "mesh_units": "mm"},
    ]
    for entry in bad:
        with pytest.raises(config_mod.ConfigError, match=r"synth\.objects\.thing"):
            config_mod.validate(_objects(entry))
