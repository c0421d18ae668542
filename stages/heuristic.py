"""Snakemake script: work/<obj>/<cap>/kinematic.npz + work/<obj>/object/ -> work/<obj>/<cap>/heuristic.npz
(hoic.refine.heuristic.heuristic_file: contact-aware references)."""

from pathlib import Path

from hoic.refine.heuristic import heuristic_file
from hoic.stage import run

run(
    snakemake,  # noqa: F821
    lambda smk: heuristic_file(
        smk.input.kinematic,
        Path(smk.input.mesh).parent,
        smk.output[0],
        table_height=smk.params.table_height,
        **smk.params.heuristic,
    ),
)
