"""Snakemake script: procedural demo mesh -> raw/<demo>/mesh.obj."""

import os

from hoic.stage import run
from hoic.synth.objects import make_mesh


def demo_mesh(smk):
    out, shape = smk.output[0], smk.params.shape
    mesh = make_mesh(shape["shape"], shape["extents_mm"])
    tmp = out + ".tmp.obj"  # trimesh picks the format from the suffix
    mesh.export(tmp)
    os.replace(tmp, out)
    return f"{out}: {len(mesh.faces)} faces, extents {mesh.extents}"


run(snakemake, demo_mesh)  # noqa: F821
