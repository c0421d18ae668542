"""Snakemake script: raw/<obj>/<cap> -> work/<obj>/<cap>/{track,fusion}.npz (hoic.tracking.track)."""

import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core per capture (open3d's OpenMP)

import logging  # noqa: E402
from pathlib import Path  # noqa: E402

from hoic.capture import CaptureError, load_object_yaml  # noqa: E402
from hoic.tracking.track import track_capture  # noqa: E402

smk = snakemake  # noqa: F821
sys.stderr = sys.stdout = open(smk.log[0], "w")
logging.basicConfig(stream=sys.stdout, level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
cap = Path(smk.input.intrinsics).parent
try:
    track_capture(cap, load_object_yaml(cap.parent), smk.output.track, smk.output.fusion,
                  seed=smk.params.seed, **smk.params.tracking)
except CaptureError as e:  # bad input: the message names the file and frame; no traceback
    print(f"error: {e}")
    sys.exit(1)
