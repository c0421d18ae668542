"""Snakemake script: train captures' references -> work/<obj>/dataset.npz (hoic.learn.dataset.package)."""

from hoic.learn.dataset import package
from hoic.stage import run


def package_references(smk):
    cfg = smk.params.package  # its ground_truth_shrink_mm belongs to rule ground_truth_object
    package(
        smk.params.train,
        smk.params.test,
        smk.input.object_xml,
        smk.output[0],
        source=cfg["source"],
        table_height=cfg["table_height"],
        min_clip_frames=cfg["min_clip_frames"],
    )


run(snakemake, package_references)  # noqa: F821
