"""Snakemake script: train captures' references -> work/<obj>/dataset.npz (hoic.dataset.package)."""
import logging
import sys

from hoic.dataset import package

sys.stderr = sys.stdout = open(snakemake.log[0], "w")  # noqa: F821
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s", stream=sys.stdout)
p = snakemake.params  # noqa: F821
cfg = p.package  # ground_truth_shrink_mm belongs to rule ground_truth_object
package(
    p.train,
    p.test,
    snakemake.input.object_xml,  # noqa: F821
    snakemake.output[0],  # noqa: F821
    source=cfg["source"],
    table_height=cfg["table_height"],
    min_clip_frames=cfg["min_clip_frames"],
)
