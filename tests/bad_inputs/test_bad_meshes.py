"""Bad object meshes (issue 15, case 4): a file that is no triangle mesh, a flat or collapsed one, one
in millimetres give one problem naming the file, through ``validate_object``, the object model
(``hoic object-model``, the ground-truth object stage) and nothing is written; an open mesh is closed
with a stated decision, fast, instead of a minute of CoACD."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from builders import write_object_yaml

from hoic.capture import CaptureError, validate_object
from hoic.object import model as object_model

ROOT = Path(__file__).resolve().parents[2]
BOX = (0.04, 0.06, 0.10)


def _text(f: Path) -> None:
    f.write_text("root:x:0:0:root:/root:/bin/bash\nthis is text, not a mesh\n")


def _random_bytes(f: Path) -> None:
    f.write_bytes(np.random.default_rng(0).bytes(600))


def _flat_box(f: Path) -> None:
    trimesh.creation.box((0.05, 0.05, 0.0)).export(f)  # watertight, volume 0 (was a 0.5 mm plate)


def _flat_plane(f: Path) -> None:
    trimesh.Trimesh(
        [[0, 0, 0], [0.05, 0, 0], [0.05, 0.05, 0.01], [0, 0.05, 0.01]], [[0, 1, 2], [0, 2, 3]]
    ).export(f)


def _nan_vertex(f: Path) -> None:
    f.write_text("v 0 0 0\nv 0.05 0 0\nv 0 nan 0\nv 0 0 0.05\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")


def _millimetres(f: Path) -> None:
    trimesh.creation.box(np.array(BOX) * 1e3).export(f)


BAD_MESHES = {  # case -> (file name, writer, words)
    "text_file_as_obj": ("mesh.obj", _text, ["no triangles", "obj format"]),
    "text_file_without_extension": ("passwd", _text, ["not a mesh format trimesh reads"]),
    "random_bytes_as_stl": ("mesh.stl", _random_bytes, ["no triangles", "stl format"]),
    "flat_watertight_box": ("mesh.obj", _flat_box, ["encloses no volume", "flat or degenerate"]),
    "flat_open_plane": ("mesh.obj", _flat_plane, ["encloses no volume"]),
    "nan_vertex": ("mesh.obj", _nan_vertex, ["not all finite"]),
    "millimetres": ("mesh.obj", _millimetres, ["100 m across", "in metres", "millimetres"]),
}


def _bad_mesh(obj: Path, case: str) -> tuple[Path, list[str]]:
    name, write, words = BAD_MESHES[case]
    write(obj / name)
    write_object_yaml(obj, mesh=name)
    return obj / name, words


def _assert_names(msg: str, path: Path, words: list[str]) -> None:
    assert msg.startswith(f"{path}: "), msg
    for w in words:
        assert w in msg, f"{w!r} not in {msg!r}"


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.mark.parametrize("case", sorted(BAD_MESHES))
def test_validator_names_the_bad_mesh(tiny_object, case):
    f, words = _bad_mesh(tiny_object, case)
    probs = validate_object(tiny_object)
    assert len(probs) == 1, probs
    _assert_names(probs[0], f, words)


@pytest.mark.parametrize("case", sorted(BAD_MESHES))
def test_object_model_refuses_the_bad_mesh_writing_nothing(tiny_object, tmp_path, case):
    f, words = _bad_mesh(tiny_object, case)
    work = tmp_path / "work"
    work.mkdir()
    with pytest.raises(CaptureError) as e:
        object_model.model_from_mesh_file(f, work / "object", "thing", mass=0.02)
    assert len(e.value.problems) == 1
    _assert_names(e.value.problems[0], f, words)
    assert _files(work) == set(), "partial output left behind"


def _hoic(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "hoic.cli", "--config", str(ROOT / "config.yaml"), *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("case", ["text_file_as_obj", "flat_watertight_box", "random_bytes_as_stl"])
def test_cli_object_model_is_one_error_not_sigabrt(tiny_object, tmp_path, case):
    f, words = _bad_mesh(tiny_object, case)
    out = tmp_path / "work" / "object"
    r = _hoic("object-model", str(tiny_object), str(f), str(out))
    assert r.returncode == 2, f"rc {r.returncode}: {r.stdout}{r.stderr}"  # CoACD aborted with -6
    errors = [x for x in r.stderr.splitlines() if x.startswith("error: ")]
    assert len(errors) == 1 and "Traceback" not in r.stderr, r.stderr
    _assert_names(errors[0].removeprefix("error: "), f, words)
    assert not (tmp_path / "work").exists() or _files(tmp_path / "work") == set()


def test_ground_truth_stage_is_one_error_naming_the_mesh(tiny_object, tmp_path):
    """stages/ground_truth_object.py as Snakemake runs it (a ``snakemake`` object in its globals)."""
    f, words = _bad_mesh(tiny_object, "text_file_as_obj")
    out, log = tmp_path / "work" / "object_gt" / "object.xml", tmp_path / "gt.log"
    code = f"""
import runpy, types
cfg = dict(coacd_threshold=0.02, max_convex_hull=16, max_ch_vertex=48, shrink_mm=0.5)
params = types.SimpleNamespace(object_model=cfg, object_dir={str(tiny_object)!r}, seed=0)
smk = types.SimpleNamespace(input=types.SimpleNamespace(mesh={str(f)!r}), output=[{str(out)!r}],
                            log=[{str(log)!r}], params=params)
runpy.run_path("stages/ground_truth_object.py", init_globals={{"snakemake": smk}})
"""
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    text = log.read_text()
    assert r.returncode == 1, f"rc {r.returncode}: {text}{r.stderr}"
    assert "Traceback" not in text, text
    errors = [x for x in text.splitlines() if x.startswith("error: ")]
    assert len(errors) == 1, text
    _assert_names(errors[0].removeprefix("error: "), f, words)
    assert not out.parent.exists() or _files(out.parent) == set()


# --------------------------------------------------------------------------- open and inside-out
def _open_box(f: Path) -> None:
    box = trimesh.creation.box(BOX)
    trimesh.Trimesh(box.vertices, box.faces[:-2]).export(f)  # one side a quad hole


def _open_bottle(f: Path) -> None:
    from hoic.synth import objects

    b = objects.make_mesh("bottle", (65, 67, 131))
    keep = b.triangles_center[:, 2] < b.bounds[1, 2] - 0.01  # the top 1 cm cut off: a wide hole
    trimesh.Trimesh(b.vertices, b.faces[keep]).export(f)


def _inside_out_box(f: Path) -> None:
    box = trimesh.creation.box(BOX)
    box.invert()
    box.export(f)


OPEN = {  # case -> (writer, decision words, volume of the solid it uses)
    "open_box_quad_hole": (_open_box, ["not watertight", "holes filled with 2 triangles"], np.prod(BOX)),
    "open_bottle_wide_hole": (_open_bottle, ["not watertight", "convex hull", "no CoACD"], None),
    "inside_out_box": (_inside_out_box, ["watertight", "turned outwards"], np.prod(BOX)),
}


@pytest.mark.parametrize("case", sorted(OPEN))
def test_open_or_inverted_mesh_gets_a_stated_solid(tiny_object, tmp_path, case, caplog, monkeypatch):
    write, words, volume = OPEN[case]
    f = tiny_object / "mesh.obj"
    write(f)
    write_object_yaml(tiny_object, mesh="mesh.obj")
    assert validate_object(tiny_object) == []  # a usable mesh, not an error
    if case == "open_bottle_wide_hole":  # the hull is one part: CoACD (a minute on the open mesh) never runs

        def no_coacd(*a, **k):
            raise AssertionError("CoACD ran on the open mesh")

        monkeypatch.setattr(object_model, "_run_coacd", no_coacd)
        volume = trimesh.load(f, force="mesh").convex_hull.volume
    with caplog.at_level(logging.INFO, logger="hoic.object.model"):
        props, n = object_model.model_from_mesh_file(
            f, tmp_path / "object", "thing", mass=0.02, shrink_mm=0.5
        )
    decision = [r.getMessage() for r in caplog.records if r.getMessage().startswith(f"{f}: ")]
    assert len(decision) == 1 and all(w in decision[0] for w in words), decision
    assert props.mass == pytest.approx(0.02) and props.volume == pytest.approx(volume, rel=1e-6)
    assert n >= 1 and (tmp_path / "object" / "object.xml").is_file()


def test_cli_object_model_prints_the_open_mesh_decision(tiny_object, tmp_path):
    f = tiny_object / "mesh.obj"
    _open_bottle(f)
    out = tmp_path / "object"
    r = _hoic("object-model", str(tiny_object), str(f), str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"WARNING {f}: not watertight" in r.stderr and "convex hull" in r.stderr, r.stderr
    assert "1 convex parts, mass 20.0 g" in r.stdout
    assert (out / "object.xml").is_file()


def test_a_killed_runs_coacd_scratch_is_removed_by_the_next(tmp_path):
    """CoACD runs in a child process with a scratch folder in the system temp; a SIGKILLed object
    stage leaves it behind, and the next run removes it (its process is gone), not a live one's."""
    import os
    import subprocess
    import sys

    from hoic.object.model import COACD_SCRATCH_PREFIX, remove_stale_scratch

    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    dead = tmp_path / f"{COACD_SCRATCH_PREFIX}{int(gone.stdout)}_abc"
    live = tmp_path / f"{COACD_SCRATCH_PREFIX}{os.getpid()}_def"
    for d in (dead, live):
        d.mkdir()
        (d / "in.npz").write_bytes(b"x")
    assert remove_stale_scratch(tmp_path) == [dead]
    assert not dead.exists() and live.is_dir()
