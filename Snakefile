# HOIC pipeline: raw RGBD captures -> kinematic tracking -> object model -> dataset -> PPO policy
# -> refinement -> metrics and rerun recordings. Rules declare files; stages/ scripts call hoic/.
from pathlib import Path

from hoic.capture import list_captures, load_object_yaml
from hoic.config import validate

configfile: "config.yaml"


validate(config)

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


rule all:
    input:
        expand("work/{obj}/validated.txt", obj=objects()),


# Demo objects only: the procedural true mesh (ground truth for synth and the benchmarks).
rule demo_mesh:
    output:
        "raw/{demo}/mesh.obj",
    params:
        shape=lambda w: config["synth"]["objects"][w.demo],
    log:
        "logs/demo_mesh/{demo}.log",
    script:
        "stages/demo_mesh.py"


rule validate_raw:
    input:
        lambda w: expand("raw/{obj}/{cap}/intrinsics.json", obj=w.obj, cap=captures(w.obj)),
    output:
        "work/{obj}/validated.txt",
    log:
        "logs/validate/{obj}.log",
    script:
        "stages/validate.py"
