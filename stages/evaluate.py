"""Snakemake script: one method's trajectory of one test capture -> results/<obj>/<cap>/eval_<method>.npz."""
import logging
import sys
from pathlib import Path

from hoic.evaluate import evaluate_file

sys.stderr = sys.stdout = open(snakemake.log[0], "w")  # noqa: F821
logging.basicConfig(stream=sys.stdout, level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
inp = snakemake.input  # noqa: F821
alignment = next(iter([inp.alignment] if isinstance(inp.alignment, str) else inp.alignment), None)
ev = evaluate_file(
    inp.trajectory, inp.kinematic, Path(inp.capture).parent, Path(inp.object_xml).parent, snakemake.output[0],  # noqa: F821
    method=snakemake.wildcards.method, alignment=alignment, **snakemake.params.metrics,  # noqa: F821
)
print(ev.row)
