"""Snakemake script: work/<obj>/<cap>/kinematic.npz + work/<obj>/object/ -> work/<obj>/<cap>/heuristic.npz
(hoic.heuristic.heuristic_file: contact-aware references)."""
import logging
import sys
from pathlib import Path

from hoic.capture import CaptureError
from hoic.heuristic import heuristic_file

smk = snakemake  # noqa: F821
sys.stderr = sys.stdout = open(smk.log[0], "w")
logging.basicConfig(stream=sys.stdout, level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
try:
    summary = heuristic_file(
        smk.input.kinematic, Path(smk.input.mesh).parent, smk.output[0],
        table_height=smk.params.table_height, **smk.params.heuristic,
    )
except CaptureError as e:
    print(f"error: {e}")
    sys.exit(1)
print(summary)
