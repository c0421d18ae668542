"""Shared test builders (plain functions; fixtures live in conftest.py).

Imported as ``from builders import ...``: a module name of its own, because several test folders
have a conftest.py and ``from conftest import`` would pick whichever was imported first.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import yaml

from hoic.capture import Intrinsics, write_json, write_png

REPO = Path(__file__).resolve().parents[1]
TINY_CONFIG = REPO / "tests" / "data" / "tiny_config.yaml"
SNAKEMAKE_ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def snakemake_workdir(root: Path, captures: tuple[str, ...] | None = None) -> Path:
    """A fresh checkout-like folder: Snakefile, rules, stages, envs, config.yaml, the demo object.yaml files.

    ``captures``: the demo objects get only these synthetic captures (config.yaml's list cut down,
    and the tiny profile's with it, copied into the folder as tiny_config.yaml: Snakemake merges
    config files key by key, so an overlay cannot take a capture away)."""
    import shutil

    for name in ("Snakefile", "config.yaml"):
        shutil.copy(REPO / name, root / name)
    for name in ("rules", "stages", "envs"):
        shutil.copytree(REPO / name, root / name)
    cfg = yaml.safe_load((REPO / "config.yaml").read_text())
    for obj in cfg["synth"]["objects"]:
        (root / "raw" / obj).mkdir(parents=True)
        shutil.copy(REPO / "raw" / obj / "object.yaml", root / "raw" / obj / "object.yaml")
    if captures is not None:
        tiny = yaml.safe_load(TINY_CONFIG.read_text())
        for c in (cfg, tiny):
            c["synth"]["captures"] = {k: v for k, v in c["synth"]["captures"].items() if k in captures}
        (root / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        (root / TINY_CONFIG.name).write_text(yaml.safe_dump(tiny, sort_keys=False))
    return root


def snakemake_cmd(wd: Path, *args: str, cores: int = 2, overlays: tuple = ()) -> list[str]:
    """The real Snakefile of ``wd`` on the tiny profile (tests/data/tiny_config.yaml, or the folder's
    own cut-down copy), then the config files ``overlays`` on top (YAML, so values keep their types;
    --config makes strings)."""
    tiny = wd / TINY_CONFIG.name if (wd / TINY_CONFIG.name).is_file() else TINY_CONFIG
    return [sys.executable, "-m", "snakemake", *args, "-d", str(wd), "-s", str(wd / "Snakefile"),
            f"-c{cores}", "--configfile", str(tiny), *map(str, overlays)]  # fmt: skip


def run_hoic(*args: str, cwd: Path, env: dict | None = None, timeout: float = 180):
    """The ``hoic`` command line in a subprocess (this checkout on PYTHONPATH): CompletedProcess."""
    import subprocess

    env = {**SNAKEMAKE_ENV, **(env or {})}
    cmd = [sys.executable, "-m", "hoic.cli", *args]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def dag_jobs(output: str) -> dict[str, int]:
    """Rule -> job count of a Snakemake run's "Job stats" table."""
    out, on = {}, False
    for line in output.splitlines():
        if line.startswith("Job stats"):
            on = True
        elif on and line.startswith("total"):
            break
        elif on and len(f := line.split()) == 2 and f[1].isdigit():
            out[f[0]] = int(f[1])
    return out


def write_tiny_capture(root: Path, n: int = 3, w: int = 64, h: int = 48, seed: int = 0) -> Path:
    """A valid capture of ``n`` frames of random colour and depth (1 mm units) in ``root``."""
    rng = np.random.default_rng(seed)
    intr = Intrinsics(w, h, 60.0, 60.0, w / 2 - 0.5, h / 2 - 0.5, 1000.0, 30.0, np.eye(4))
    write_json(root / "intrinsics.json", intr.to_json())
    for i in range(n):
        write_png(root / "color" / f"{i:06d}.png", rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
        write_png(root / "depth" / f"{i:06d}.png", rng.integers(400, 900, (h, w), dtype=np.uint16))
    return root


def write_object_yaml(obj_dir: Path, **overrides) -> Path:
    data = {
        "name": obj_dir.name,
        "mass": 0.02,
        "color_hints": {"object_rgb": [200, 50, 40]},
        "test_captures": ["cap_000"],
    }
    data.update(overrides)
    obj_dir.mkdir(parents=True, exist_ok=True)
    (obj_dir / "object.yaml").write_text(yaml.safe_dump(data))
    return obj_dir / "object.yaml"


EVAL_BOX_EXTENTS = (0.06, 0.06, 0.04)  # m: a flat box, one convex part (no CoACD in tests)


def write_eval_object(obj_dir: Path, extents=EVAL_BOX_EXTENTS, mass: float = 0.02) -> Path:
    """work/<obj>/object/ for a box centred on its frame: mesh.obj, one collision part 1.5 mm
    inside, object.xml (``hoic.object.model`` writes it exactly as the object stage does)."""
    import trimesh

    from hoic.object import model as object_model

    mesh = trimesh.creation.box(extents)
    parts = [object_model.shrink_convex(mesh, 0.0015)]
    object_model.write_object_model(obj_dir, "box", mesh, parts, mass=mass)
    return obj_dir


def eval_intrinsics(w: int = 160, h: int = 120) -> Intrinsics:
    """A camera 0.5 m above the world origin looking straight down (image up = world +y)."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # OpenCV axes: x right, y down (world -y), z forward (-z)
    T[:3, 3] = [0.0, 0.0, 0.5]
    return Intrinsics(w, h, 150.0, 150.0, w / 2 - 0.5 + 3.0, h / 2 - 0.5 - 2.0, 1000.0, 30.0, T)


def write_eval_capture(
    cap: Path, n: int, labels: dict | None = None, masks: list | None = None, intr: Intrinsics | None = None
) -> Path:
    """A capture folder of ``n`` frames (flat colour, constant depth) with optional labels.npz and
    label masks (list of (H, W) bool), for the evaluation and recording tests."""
    intr = intr or eval_intrinsics()
    write_json(cap / "intrinsics.json", intr.to_json())
    for i in range(n):
        write_png(cap / "color" / f"{i:06d}.png", np.full((intr.height, intr.width, 3), 90, np.uint8))
        write_png(cap / "depth" / f"{i:06d}.png", np.full((intr.height, intr.width), 480, np.uint16))
    if labels:
        (cap / "labels").mkdir(parents=True, exist_ok=True)
        np.savez(cap / "labels" / "labels.npz", **labels)
    for i, m in enumerate(masks or []):
        write_png(cap / "labels" / "mask" / f"{i:06d}.png", (np.asarray(m, np.uint8) * 255))
    return cap
