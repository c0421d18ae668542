"""Snakemake script: every capture's fusion.npz -> work/<obj>/object/{mesh.obj, collision/, object.xml,
frames.json} (hoic.object.canonical.build_object)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before open3d is imported

from pathlib import Path  # noqa: E402

from hoic.capture import load_object_yaml  # noqa: E402
from hoic.object.canonical import build_object  # noqa: E402
from hoic.stage import run  # noqa: E402


def build(smk):
    fusion = {Path(f).parent.name: f for f in smk.input.fusion}
    build_object(
        fusion,
        load_object_yaml(Path(smk.input.meta).parent),
        Path(smk.output.xml).parent,
        seed=smk.params.seed,
        **smk.params.object_model,
    )


run(snakemake, build)  # noqa: F821
