"""Snakemake script: every evaluation npz of an object -> results/<obj>/metrics.{csv,md,png}."""
import sys

from hoic.evaluate import read_row
from hoic.metrics_table import write_metrics

sys.stderr = sys.stdout = open(snakemake.log[0], "w")  # noqa: F821
rows = [read_row(p) for p in snakemake.input.evaluations]  # noqa: F821
write_metrics(snakemake.wildcards.obj, rows, *snakemake.output)  # noqa: F821
print(open(snakemake.output[1]).read())  # noqa: F821
