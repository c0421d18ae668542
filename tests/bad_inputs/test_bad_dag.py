"""Bad raw/<object>/ folders through the real Snakefile: validation is part of every target's DAG
(package.source heuristic and kinematic alike), so the run stops with a message naming the file,
and no metrics table is written."""

from __future__ import annotations

import subprocess

import pytest
from builders import SNAKEMAKE_ENV, snakemake_cmd, snakemake_workdir, write_object_yaml, write_tiny_capture


def _snakemake(wd, *args):
    return subprocess.run(snakemake_cmd(wd, *args, cores=1), cwd=wd, env=SNAKEMAKE_ENV, capture_output=True,
                          text=True, timeout=300)  # fmt: skip


def _only_object_yaml(obj):
    write_object_yaml(obj, test_captures=[])


def _no_test_capture(obj):
    write_object_yaml(obj, test_captures=[])
    write_tiny_capture(obj / "cap_000")


def _test_capture_missing(obj):
    write_object_yaml(obj, test_captures=["cap_001"])
    write_tiny_capture(obj / "cap_000")


CASES = {
    "only_object_yaml": (_only_object_yaml, ["raw/thing: no captures", "'test_captures' is empty"]),
    "no_test_capture": (_no_test_capture, ["raw/thing/object.yaml: 'test_captures' is empty"]),
    "test_capture_missing": (_test_capture_missing, ["cap_001"]),
}


@pytest.mark.parametrize("source", ["heuristic", "kinematic"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_object_folder_stops_the_dag(tmp_path, case, source):
    wd = snakemake_workdir(tmp_path)
    make, messages = CASES[case]
    make(wd / "raw" / "thing")
    # -k: a job that may run beside the failing validation (tracking a valid capture) does not hide it
    r = _snakemake(wd, "results/thing/metrics.csv", "-k", "--config", f"package={{'source': '{source}'}}")
    out = r.stdout + r.stderr
    assert r.returncode != 0, out[-3000:]
    logs = "".join(p.read_text() for p in (wd / "logs").rglob("*.log")) if (wd / "logs").is_dir() else ""
    for m in messages:
        assert m in out + logs, (m, out[-3000:], logs[-2000:])
    assert not (wd / "results" / "thing" / "metrics.csv").exists()
    assert not (wd / "work" / "thing" / "validated.txt").exists()
