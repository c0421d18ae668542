"""Snakemake script: every evaluation npz of an object -> results/<obj>/metrics.{csv,md,png}."""

from pathlib import Path

from hoic.eval.evaluate import read_row
from hoic.eval.metrics_table import write_metrics
from hoic.stage import run


def metrics(smk):
    write_metrics(smk.wildcards.obj, [read_row(p) for p in smk.input.evaluations], *smk.output)
    return Path(smk.output[1]).read_text()


run(snakemake, metrics)  # noqa: F821
