"""The project's folder layout, one place for the Snakefile (rules/common.smk) and the ``hoic``
command: raw/<object>/ (object.yaml + one folder per capture; the demo objects' captures are planned
by config ``synth``), work/<object>/ (intermediate files, the object model, the policy bundle) and
results/<object>/ (metrics, refined sequences, recordings)."""

from __future__ import annotations

from pathlib import Path

from hoic.capture import list_captures, load_object_yaml

RAW, WORK, RESULTS = Path("raw"), Path("work"), Path("results")


def objects(raw: Path = RAW) -> list[str]:
    """Every object folder in ``raw`` (demo objects and user objects alike): a folder with an object.yaml."""
    return sorted(p.name for p in Path(raw).iterdir() if (p / "object.yaml").is_file())


def captures(obj: str, synth: dict, raw: Path = RAW) -> list[str]:
    """Capture names of an object: the planned ones for a demo object (config ``synth``), the
    capture folders found otherwise."""
    if obj in synth["objects"]:
        return sorted(synth["captures"])
    return list_captures(Path(raw) / obj)


def test_captures(obj: str, raw: Path = RAW) -> list[str]:
    return load_object_yaml(Path(raw) / obj)["test_captures"]


def train_captures(obj: str, synth: dict, raw: Path = RAW) -> list[str]:
    test = test_captures(obj, raw)
    return [c for c in captures(obj, synth, raw) if c not in test]


def object_work(capture: Path) -> Path:
    """work/<object> of a raw capture folder raw/<object>/<capture>."""
    return WORK / Path(capture).resolve().parent.name


def policy_file(work_obj: Path) -> Path:
    """The exported policy in work/<object> (its bundle, config.yaml, two folders up)."""
    return Path(work_obj) / "policy" / "exported" / "policy.pt"
