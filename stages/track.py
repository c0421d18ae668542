"""Snakemake script: raw/<obj>/<cap> -> work/<obj>/<cap>/{track,fusion}.npz (hoic.tracking.track)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core per capture (open3d's OpenMP), before its import

from pathlib import Path  # noqa: E402

from hoic.capture import load_object_yaml  # noqa: E402
from hoic.stage import run  # noqa: E402
from hoic.tracking.track import track_capture  # noqa: E402


def track(smk):
    cap = Path(smk.input.intrinsics).parent
    track_capture(
        cap,
        load_object_yaml(cap.parent),
        smk.output.track,
        smk.output.fusion,
        seed=smk.params.seed,
        **smk.params.tracking,
    )


run(snakemake, track)  # noqa: F821
