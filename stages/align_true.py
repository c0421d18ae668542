"""Snakemake script (evaluation only): reconstructed mesh vs the object's true mesh ->
work/<obj>/object/object_from_true.json. Never an input of tracking or of the object model."""

import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")

from hoic.tracking.evaluation import write_alignment  # noqa: E402

smk = snakemake  # noqa: F821
sys.stderr = sys.stdout = open(smk.log[0], "w")
res = write_alignment(os.path.dirname(smk.input.mesh), smk.input.true_mesh, smk.output[0],
                      seed=smk.params.seed)
print({k: v for k, v in res.items() if not k.startswith("object_from_true")})
