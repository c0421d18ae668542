"""Snakemake script: every capture's fusion.npz -> work/<obj>/object/{mesh.obj, collision/, object.xml,
frames.json} (hoic.tracking.canonical.build_object)."""

import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")

import logging  # noqa: E402
from pathlib import Path  # noqa: E402

from hoic.capture import CaptureError, load_object_yaml  # noqa: E402
from hoic.tracking.canonical import build_object  # noqa: E402

smk = snakemake  # noqa: F821
sys.stderr = sys.stdout = open(smk.log[0], "w")
logging.basicConfig(stream=sys.stdout, level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
fusion = {Path(f).parent.name: f for f in smk.input.fusion}
try:
    build_object(fusion, load_object_yaml(Path(smk.input.meta).parent), Path(smk.output.xml).parent,
                 seed=smk.params.seed, **smk.params.object_model)
except CaptureError as e:
    print(f"error: {e}")
    sys.exit(1)
