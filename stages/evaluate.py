"""Snakemake script: one method's trajectory of one test capture -> results/<obj>/<cap>/eval_<method>.npz."""

from pathlib import Path

from hoic.eval.evaluate import evaluate_file
from hoic.stage import run


def evaluate(smk):
    inp = smk.input
    alignment = next(iter([inp.alignment] if isinstance(inp.alignment, str) else inp.alignment), None)
    return evaluate_file(
        inp.trajectory,
        inp.kinematic,
        Path(inp.capture).parent,
        Path(inp.object_xml).parent,
        smk.output[0],
        method=smk.wildcards.method,
        alignment=alignment,
        **smk.params.metrics,
    ).row


run(snakemake, evaluate)  # noqa: F821
