"""Snakemake script: the object's true mesh + object.yaml mass -> work/<obj>/object_gt/ (the object
model used when training on ground-truth references, ``package.source: ground_truth``)."""

from pathlib import Path

from hoic.capture import load_object_yaml
from hoic.object import model as object_model
from hoic.stage import run


def ground_truth_object(smk):
    meta = load_object_yaml(smk.params.object_dir)
    props, n = object_model.model_for_object(
        smk.input.mesh, Path(smk.output[0]).parent, meta, smk.params.object_model, seed=smk.params.seed
    )
    return f"{smk.output[0]}: {n} parts, mass {props.mass * 1e3:.1f} g"


run(snakemake, ground_truth_object)  # noqa: F821
