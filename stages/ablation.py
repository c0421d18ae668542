"""Snakemake script: every ablation variant's evaluations, refinements and policy ->
results/<obj>/ablation.{csv,md,png} (hoic.eval.ablation)."""

from pathlib import Path

from hoic.eval.ablation import ablation_row, write_ablation
from hoic.eval.evaluate import read_row
from hoic.learn.train import read_curves
from hoic.stage import run


def ablation(smk):
    inp, caps = smk.input, list(smk.params.captures)
    rows, curves = [], {}
    for i, (variant, label) in enumerate(smk.params.variants.items()):
        policy_dir = Path(inp.policies[i]).parent.parent
        for j in range(len(caps)):
            k = i * len(caps) + j
            row = read_row(inp.evaluations[k])
            rows.append(ablation_row(variant, label, row, inp.refined[k], policy_dir / "summary.json"))
        curves[label] = read_curves(policy_dir).get("reward/reward", [])
    write_ablation(smk.wildcards.obj, rows, curves, *smk.output)
    return Path(smk.output[1]).read_text()


run(snakemake, ablation)  # noqa: F821
