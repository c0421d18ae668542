"""Snakemake script: a synth.objects entry (procedural shape or mesh file) -> raw/<name>/mesh.obj."""

from hoic.stage import run
from hoic.synth.objects import write_true_mesh


def demo_mesh(smk):
    return write_true_mesh(smk.output[0], smk.params.entry)


run(snakemake, demo_mesh)  # noqa: F821
