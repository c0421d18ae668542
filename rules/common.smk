# Shared by every rules/*.smk: the validated config's helpers, the object and capture lists of raw/,
# the wildcard constraints. Included first by the Snakefile.
from pathlib import Path

from hoic.eval.ablation import is_main, variant_config
from hoic.capture import list_captures, load_object_yaml
from hoic.config import train_config
from hoic.resources import CLUSTER_THREADS, rule_resources  # resources: of every rule (cluster runs)


DEMO_OBJECTS = sorted(config["synth"]["objects"])
RAW = Path("raw")


def objects():
    """Every object folder in raw/ (demo objects and user objects alike)."""
    return sorted(p.name for p in RAW.iterdir() if (p / "object.yaml").is_file())


def captures(obj):
    """Capture names of an object: planned ones for demo objects, found folders otherwise."""
    if obj in DEMO_OBJECTS:
        return sorted(config["synth"]["captures"])
    return list_captures(RAW / obj)


def test_captures(obj):
    return load_object_yaml(RAW / obj)["test_captures"]


def train_captures(obj):
    return [c for c in captures(obj) if c not in test_captures(obj)]


wildcard_constraints:
    obj=r"[A-Za-z0-9_\-]+",
    cap=r"[A-Za-z0-9_\-]+",
    demo="|".join(DEMO_OBJECTS) or "^$",
