"""Snakemake script: work/<obj>/<cap>/kinematic.npz + the object's policy -> results/<obj>/<cap>/refined.npz
(hoic.refine.offline.refine_file; the main policy or an ablation variant's)."""

from hoic.refine.offline import refine_file
from hoic.stage import run


def refine(smk):
    p = smk.params
    return refine_file(
        smk.input.kinematic,
        smk.input.policy,
        smk.input.object_xml,
        smk.output[0],
        table_height=p.table_height,
        **p.refine,
    )


run(snakemake, refine)  # noqa: F821
