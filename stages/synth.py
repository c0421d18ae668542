"""Snakemake script: one synthetic capture raw/<demo>/<cap>/ (its intrinsics.json is written last)."""

import logging
import sys
from pathlib import Path

from hoic.synth.generate import generate_capture

sm = snakemake  # noqa: F821
sys.stderr = sys.stdout = open(sm.log[0], "w")
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s", stream=sys.stdout)
out = Path(sm.output[0]).parent
stats = generate_capture(out.parent, out.name, sm.params.seconds, sm.params.seed, **sm.params.synth)
print(stats)
