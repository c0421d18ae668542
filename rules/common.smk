# Shared by every rules/*.smk: the validated config's helpers, the object and capture lists of raw/,
# the wildcard constraints. Included first by the Snakefile.
from functools import partial

from hoic import paths
from hoic.capture import load_object_yaml
from hoic.eval.ablation import is_main, variant_config
from hoic.config import train_config
from hoic.resources import CLUSTER_THREADS, rule_resources  # resources: of every rule (cluster runs)

DEMO_OBJECTS = sorted(config["synth"]["objects"])
# raw/ as the rules see it (hoic/paths.py, shared with the hoic command)
objects = paths.objects
captures = partial(paths.captures, synth=config["synth"])
test_captures = paths.test_captures
RAW = paths.RAW
train_captures = partial(paths.train_captures, synth=config["synth"])


wildcard_constraints:
    obj=r"[A-Za-z0-9_\-]+",
    cap=r"[A-Za-z0-9_\-]+",
    demo="|".join(DEMO_OBJECTS) or "^$",
