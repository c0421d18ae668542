"""Snakemake script: the object's true mesh + object.yaml mass -> work/<obj>/object_gt/ (the object
model used when training on ground-truth references, ``package.source: ground_truth``)."""
import logging
import sys
from pathlib import Path

import trimesh

from hoic import object_model
from hoic.capture import load_object_yaml

sys.stderr = sys.stdout = open(snakemake.log[0], "w")  # noqa: F821
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s", stream=sys.stdout)
cfg = snakemake.params.object_model  # noqa: F821
meta = load_object_yaml(snakemake.params.object_dir)  # noqa: F821
mesh = trimesh.load(snakemake.input.mesh, force="mesh")  # noqa: F821
parts = object_model.convex_parts(
    mesh, threshold=cfg["coacd_threshold"], max_convex_hull=cfg["max_convex_hull"],
    max_ch_vertex=cfg["max_ch_vertex"], shrink_mm=cfg["shrink_mm"], seed=snakemake.params.seed,  # noqa: F821
)
props = object_model.write_object_model(
    Path(snakemake.output[0]).parent, meta["name"], mesh, parts, mass=meta.get("mass"),  # noqa: F821
    density=meta.get("density"),
)
print(f"{snakemake.output[0]}: {len(parts)} parts, mass {props.mass * 1e3:.1f} g")  # noqa: F821
