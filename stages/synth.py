"""Snakemake script: one synthetic capture raw/<demo>/<cap>/ (its intrinsics.json is written last);
its duration is the one synth.captures entry in the rule's params."""

from pathlib import Path

from hoic.stage import run
from hoic.synth.generate import generate_capture


def synth(smk):
    out = Path(smk.output[0]).parent
    return generate_capture(out.parent, out.name, None, smk.params.seed, **smk.params.synth)


run(snakemake, synth)  # noqa: F821
