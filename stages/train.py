"""Snakemake script: work/<obj>/dataset.npz -> work/<obj>/policy/ (hoic.learn.train.train; resumes from the
newest checkpoint when re-run after a kill, appending to the log)."""

from pathlib import Path

from hoic.learn.train import train
from hoic.stage import run


def train_policy(smk):
    train(
        smk.input.dataset,
        Path(smk.output.policy).parent.parent,
        config=smk.params.config,
        threads=smk.threads,
    )


run(snakemake, train_policy, append=True)  # noqa: F821
