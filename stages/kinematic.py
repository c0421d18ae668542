"""Snakemake script: work/<obj>/<cap>/track.npz + work/<obj>/object/{frames.json,mesh.obj} + the raw
capture -> work/<obj>/<cap>/kinematic.npz (object poses in the canonical mesh frame, refit to the
object model: config kinematic)."""

from pathlib import Path

from hoic.object.canonical import write_kinematic
from hoic.stage import run

run(
    snakemake,  # noqa: F821
    lambda smk: write_kinematic(
        smk.input.track,
        Path(smk.input.frames).parent,
        smk.wildcards.cap,
        smk.output[0],
        capture_dir=Path(smk.input.intrinsics).parent,
        refit=smk.params.kinematic,
        seed=smk.params.seed,
    ),
)
