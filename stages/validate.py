"""Snakemake script: hoic validate raw/<obj> -> work/<obj>/validated.txt (only when valid)."""
import sys
from pathlib import Path

from hoic.capture import CaptureError, validate_object

sys.stderr = sys.stdout = open(snakemake.log[0], "w")  # noqa: F821
obj = Path("raw") / Path(snakemake.output[0]).parent.name  # noqa: F821
problems = validate_object(obj)
if problems:
    raise CaptureError(problems)
Path(snakemake.output[0]).write_text(f"{obj}: ok\n")  # noqa: F821
