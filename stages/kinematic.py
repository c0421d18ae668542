"""Snakemake script: work/<obj>/<cap>/track.npz + work/<obj>/object/frames.json ->
work/<obj>/<cap>/kinematic.npz (object poses in the canonical mesh frame)."""

from pathlib import Path

from hoic.object.canonical import write_kinematic
from hoic.stage import run

run(
    snakemake,  # noqa: F821
    lambda smk: write_kinematic(
        smk.input.track, Path(smk.input.frames).parent, smk.wildcards.cap, smk.output[0]
    ),
)
