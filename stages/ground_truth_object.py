"""Snakemake script: the object's true mesh + object.yaml mass -> work/<obj>/object_gt/ (the object
model used when training on ground-truth references, ``package.source: ground_truth``)."""

import logging
import sys
from pathlib import Path

from hoic import object_model
from hoic.capture import CaptureError, load_object_yaml

smk = snakemake  # noqa: F821
sys.stderr = sys.stdout = open(smk.log[0], "w")
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s", stream=sys.stdout)
cfg = smk.params.object_model
try:  # bad input (object.yaml, a mesh that is no solid): one message naming the file, nothing written
    meta = load_object_yaml(smk.params.object_dir)
    props, n = object_model.model_for_object(
        smk.input.mesh, Path(smk.output[0]).parent, meta, cfg, seed=smk.params.seed
    )
except CaptureError as e:
    print(f"error: {e}")
    sys.exit(1)
print(f"{smk.output[0]}: {n} parts, mass {props.mass * 1e3:.1f} g")
