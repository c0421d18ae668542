"""Snakemake script (evaluation only): reconstructed mesh vs the object's true mesh ->
work/<obj>/object/object_from_true.json. Never an input of tracking or of the object model."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before open3d is imported

from hoic.eval.tracking import write_alignment  # noqa: E402
from hoic.stage import run  # noqa: E402


def align_true(smk):
    res = write_alignment(
        os.path.dirname(smk.input.mesh), smk.input.true_mesh, smk.output[0], seed=smk.params.seed
    )
    return {k: v for k, v in res.items() if not k.startswith("object_from_true")}


run(snakemake, align_true)  # noqa: F821
