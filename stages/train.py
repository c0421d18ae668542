"""Snakemake script: work/<obj>/dataset.npz -> work/<obj>/policy/ (hoic.train.train; resumes from the
newest checkpoint when re-run after a kill)."""
import logging
import sys
from pathlib import Path

from hoic.train import train

sys.stderr = sys.stdout = open(snakemake.log[0], "a")  # noqa: F821  (append: a resumed run keeps the log)
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s", stream=sys.stdout)
out = Path(snakemake.output.policy).parent.parent  # noqa: F821
train(snakemake.input.dataset, out, config=snakemake.params.config, threads=snakemake.threads)  # noqa: F821
