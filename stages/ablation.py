"""Snakemake script: every ablation variant's evaluations, refinements and policy ->
results/<obj>/ablation.{csv,md,png} (hoic.ablation)."""
import sys
from pathlib import Path

from hoic.ablation import ablation_row, write_ablation
from hoic.evaluate import read_row
from hoic.train import read_curves

sys.stderr = sys.stdout = open(snakemake.log[0], "w")  # noqa: F821
inp, p = snakemake.input, snakemake.params  # noqa: F821
caps = list(p.captures)
rows, curves = [], {}
for i, (variant, label) in enumerate(p.variants.items()):
    policy_dir = Path(inp.policies[i]).parent.parent
    for j in range(len(caps)):
        k = i * len(caps) + j
        rows.append(ablation_row(variant, label, read_row(inp.evaluations[k]), inp.refined[k],
                                 policy_dir / "summary.json"))
    curves[label] = read_curves(policy_dir).get("reward/reward", [])
write_ablation(snakemake.wildcards.obj, rows, curves, *snakemake.output)  # noqa: F821
print(open(snakemake.output[1]).read())  # noqa: F821
