"""Snakemake script: procedural demo mesh -> raw/<demo>/mesh.obj."""
import os
import sys

from hoic.synth.objects import make_mesh

sys.stderr = sys.stdout = open(snakemake.log[0], "w")  # noqa: F821
out = snakemake.output[0]  # noqa: F821
mesh = make_mesh(snakemake.params.shape["shape"], snakemake.params.shape["extents_mm"])  # noqa: F821
tmp = out + ".tmp.obj"
mesh.export(tmp)
os.replace(tmp, out)
print(f"{out}: {len(mesh.faces)} faces, extents {mesh.extents}")
