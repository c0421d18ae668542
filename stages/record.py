"""Snakemake script: a test capture's trajectories + metric series -> results/<obj>/<cap>.rrd."""
import logging
import sys
from pathlib import Path

from hoic.record import record_file

sys.stderr = sys.stdout = open(snakemake.log[0], "w")  # noqa: F821
logging.basicConfig(stream=sys.stdout, level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
inp = snakemake.input  # noqa: F821
record_file(
    snakemake.output[0], Path(inp.capture).parent, inp.kinematic, inp.refined, Path(inp.object_xml).parent,  # noqa: F821
    {"kinematic": inp.eval_kinematic, "hoic": inp.eval_hoic}, **snakemake.params.record,  # noqa: F821
)
