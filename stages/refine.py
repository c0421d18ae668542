"""Snakemake script: work/<obj>/<cap>/kinematic.npz + the object's policy -> results/<obj>/<cap>/refined.npz
(hoic.refine.refine_file; the main policy or an ablation variant's)."""
import logging
import sys

from hoic.capture import CaptureError
from hoic.refine import refine_file

sys.stderr = sys.stdout = open(snakemake.log[0], "w")  # noqa: F821
logging.basicConfig(stream=sys.stdout, level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
p = snakemake.params  # noqa: F821
try:
    summary = refine_file(
        snakemake.input.kinematic, snakemake.input.policy, snakemake.input.object_xml, snakemake.output[0],  # noqa: F821
        table_height=p.table_height, env=p.env, rewards=p.rewards, contact_model=p.contact_model, **p.refine,
    )
except CaptureError as e:
    print(f"error: {e}")
    sys.exit(1)
print(summary)
