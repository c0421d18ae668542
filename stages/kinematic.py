"""Snakemake script: work/<obj>/<cap>/track.npz + work/<obj>/object/frames.json ->
work/<obj>/<cap>/kinematic.npz (object poses in the canonical mesh frame)."""

import sys
from pathlib import Path

from hoic.capture import CaptureError
from hoic.tracking.canonical import write_kinematic

smk = snakemake  # noqa: F821
sys.stderr = sys.stdout = open(smk.log[0], "w")
try:
    print(write_kinematic(smk.input.track, Path(smk.input.frames).parent, smk.wildcards.cap, smk.output[0]))
except CaptureError as e:
    print(f"error: {e}")
    sys.exit(1)
