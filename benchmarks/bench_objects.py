"""The objects of ``benchmarks/synth.py --objects`` and ``benchmarks/tracking.py --raw``: each named
object laid out in a scratch raw folder (default benchmarks/out/raw/, git-ignored) as a user lays
out their own, and its per-object results file benchmarks/out/<name>.json.

A name is a ``config.yaml`` ``synth.objects`` entry (a demo shape, or a user's mesh file: its
``raw/<name>/`` object.yaml and mesh file are copied) or one of the five built-in test shapes of
``hoic.testing.shapes`` (mug, sphere, lying_cylinder, l_block, open_scan: an STL in millimetres and
an object.yaml, with the config entry ``{mesh: <name>.stl, mesh_units: mm}`` laid over the config).
The true mesh is then made as rule ``demo_mesh`` makes it and the capture as rule ``synth`` makes
it (``hoic.synth.objects.write_true_mesh``, ``hoic.synth.generate.generate_capture``).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out"
SCRATCH = OUT / "raw"
CAPTURE = "test_000"  # the capture each object gets (its test capture)
RESERVED = {"synth", "tracking", "tracking_captures", "qp", "env", "learning", "evaluate", "refine", "pipeline"}


def known(cfg: dict) -> list[str]:
    from hoic.testing import shapes

    return sorted(cfg["synth"]["objects"]) + sorted(
        n for n in shapes.SHAPES if n not in cfg["synth"]["objects"]
    )


def prepare(name: str, cfg: dict, scratch: Path = SCRATCH) -> tuple[Path, dict]:
    """scratch/<name>/ afresh, with object.yaml (test capture ``CAPTURE``) and, for a mesh-file
    object, its mesh file; returns (folder, synth.objects entry)."""
    from hoic.testing import shapes

    if name in RESERVED:
        raise ValueError(f"{name!r}: the name of a benchmark's own results file; rename the object")
    entries = cfg["synth"]["objects"]
    obj = Path(scratch) / name
    if obj.exists():
        shutil.rmtree(obj)
    obj.mkdir(parents=True)
    if name in entries:
        entry = dict(entries[name])
        src = ROOT / "raw" / name
        meta = yaml.safe_load((src / "object.yaml").read_text())
        meta["test_captures"] = [CAPTURE]
        if "mesh" in entry:
            shutil.copy2(src / entry["mesh"], obj / entry["mesh"])
        (obj / "object.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    elif name in shapes.SHAPES:
        entry = shapes.write_mesh_object(scratch, name, test_capture=CAPTURE)
    else:
        raise ValueError(
            f"{name!r}: neither a config synth.objects entry nor a built-in shape ({', '.join(known(cfg))})"
        )
    return obj, entry


def write_results(name: str, values: dict) -> Path:
    """Merge ``values`` (flat, numeric) into benchmarks/out/<name>.json (synth and tracking each
    write their own keys), atomically."""
    path = OUT / f"{name}.json"
    old = json.loads(path.read_text()) if path.is_file() else {}
    old.update(values)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(old, indent=1))
    os.replace(tmp, path)
    return path


def apply_overrides(cfg: dict, pairs: list[str]) -> dict:
    """Apply ``--set`` overrides in place: dotted keys, YAML values (tracking.carry.enabled=true)."""
    for kv in pairs:
        key, _, value = kv.partition("=")
        *path, last = key.split(".")
        node = cfg
        for k in path:
            node = node[k]
        node[last] = yaml.safe_load(value)
    return cfg
