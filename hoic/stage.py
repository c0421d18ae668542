"""The runner of every ``stages/*.py`` Snakemake script: the job's log file takes stdout, stderr and
logging; bad input (``CaptureError``, whose message names the file) ends the job with one
``error: ...`` line and exit status 1 instead of a traceback; the stage's return value, if any, is
printed as its summary. A stage script is then only the call of its ``hoic`` function."""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from typing import Any

from hoic.capture import CaptureError

LOG_FORMAT = "%(asctime)s %(levelname)s %(message)s"


def run(smk: Any, body: Callable[[Any], Any], *, append: bool = False) -> None:
    """Run ``body(smk)`` as the job of Snakemake's ``snakemake`` object ``smk``. ``append``: keep the
    log of an earlier attempt (a resumed training)."""
    log = open(smk.log[0], "a" if append else "w")  # noqa: SIM115 - the job's stdout until it exits
    sys.stdout = sys.stderr = log
    logging.basicConfig(stream=log, level=logging.INFO, format=LOG_FORMAT, force=True)
    try:
        result = body(smk)
    except CaptureError as e:
        print(f"error: {e}")
        sys.exit(1)
    if result is not None:
        print(result)
