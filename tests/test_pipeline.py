"""The whole pipeline through the real Snakefile: lint, config validation naming the key, and the
tiny profile (tests/data/tiny_config.yaml) from nothing to metrics and recordings, for a demo
object and for a new object dropped into raw/, killed half-way and resumed with
--rerun-incomplete; then `hoic live` on the result."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from builders import REPO, SNAKEMAKE_ENV, dag_jobs, snakemake_cmd, snakemake_workdir

from hoic.eval.metrics_table import read_metrics_csv


def _run(wd: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    r = subprocess.run(
        snakemake_cmd(wd, *args), cwd=wd, env=SNAKEMAKE_ENV, capture_output=True, text=True, timeout=timeout
    )
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
    return r


def test_snakefile_lint_is_clean():
    r = subprocess.run(
        [sys.executable, "-m", "snakemake", "--lint"],
        cwd=REPO,
        env=SNAKEMAKE_ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0 and "Lints for" not in r.stdout + r.stderr, r.stdout[-3000:] + r.stderr[-3000:]


def test_bad_config_names_the_key(tmp_path):
    wd = snakemake_workdir(tmp_path)
    r = subprocess.run(
        snakemake_cmd(wd, "-n", "results/box/metrics.csv", "--config", "refine={'num_threads': 0}"),
        cwd=wd,
        env=SNAKEMAKE_ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode != 0
    assert "config key refine.num_threads" in r.stdout + r.stderr, r.stdout[-2000:] + r.stderr[-2000:]


def test_ablation_target_trains_only_the_variants_that_differ(tmp_path):
    """results/<obj>/ablation.csv: 10 variants, 8 trainings (SCM and N = 5 are the main policy)."""
    wd = snakemake_workdir(tmp_path)
    jobs = _jobs(_run(wd, "-n", "results/box/ablation.csv"))
    assert jobs["train"] == 1 and jobs["train_ablation"] == 8 and jobs["refine_ablation"] == 8, jobs
    assert jobs["evaluate"] == 9 and jobs["ablation"] == 1, jobs  # 8 variants + hoic, one test capture
    default = _jobs(_run(wd, "-n", "results/box/metrics.csv"))
    assert "train_ablation" not in default and "ablation" not in default  # not part of the main target


def _mtimes(wd: Path, pattern: str) -> dict[str, float]:
    return {str(p): p.stat().st_mtime for p in sorted(wd.glob(pattern))}


def _jobs(r: subprocess.CompletedProcess) -> dict[str, int]:
    return dag_jobs(r.stdout + r.stderr)


@pytest.mark.slow
def test_tiny_pipeline_demo_and_new_object_killed_and_resumed(tmp_path):
    wd = snakemake_workdir(tmp_path, captures=("train_000", "test_000"))  # one training capture is enough
    # two synthetic box captures first, to make a new, non-demo object out of them
    _run(wd, "raw/box/train_000/intrinsics.json", "raw/box/test_000/intrinsics.json")
    crate = wd / "raw" / "crate"
    for cap in ("train_000", "test_000"):
        shutil.copytree(wd / "raw" / "box" / cap, crate / cap)
    shutil.copy(wd / "raw" / "box" / "mesh.obj", crate / "mesh.obj")
    meta = yaml.safe_load((wd / "raw" / "box" / "object.yaml").read_text())
    meta.update(name="crate", mass=0.03, test_captures=["test_000"])
    (crate / "object.yaml").write_text(yaml.safe_dump(meta))

    # the whole DAG for both objects, killed once training has started ...
    targets = ("results/box/metrics.csv", "results/crate/metrics.csv")
    cold = _jobs(_run(wd, *targets, "-n"))
    made_first = _mtimes(wd, "raw/box/*/intrinsics.json")
    p = subprocess.Popen(
        snakemake_cmd(wd, *targets),
        cwd=wd,
        env=SNAKEMAKE_ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    t0 = time.time()
    while p.poll() is None and not list(wd.glob("logs/train/*.log")) and time.time() - t0 < 500:
        time.sleep(0.5)
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    # ... and resumed with --rerun-incomplete: what finished before the kill is not redone
    left = _jobs(_run(wd, *targets, "-n", "--rerun-incomplete"))
    assert sum(left.values()) < sum(cold.values()) and left.get("track", 0) < cold["track"], (cold, left)
    _run(wd, "--unlock")  # a hard kill leaves Snakemake's lock behind
    _run(wd, *targets, "--rerun-incomplete")
    after = _mtimes(wd, "raw/box/*/intrinsics.json")
    assert {k: after[k] for k in made_first} == made_first

    for obj in ("box", "crate"):
        rows = read_metrics_csv(wd / "results" / obj / "metrics.csv")
        assert [(r["method"], r["capture"]) for r in rows] == [
            ("kinematic", "test_000"),
            ("heuristic", "test_000"),
            ("hoic", "test_000"),
        ]
        assert all(np.isfinite(r["phys_pct"]) and np.isfinite(r["obj_pos_err_mm"]) for r in rows)
        assert (wd / "results" / obj / "test_000.rrd").stat().st_size > 0
        with np.load(wd / "results" / obj / "test_000" / "refined.npz") as z:
            assert z["hand_pose"].shape == (60, 26) and z["resets"].shape == (60,)
        stages = ("track", "object", "package", "train", "refine", "evaluate", "record", "metrics")
        for stage in stages + (("synth",) if obj == "box" else ()):  # crate's captures are its own
            assert list(wd.glob(f"logs/{stage}/{obj}*")), (stage, obj)
    assert not list(wd.glob("results/**/.*tmp*")) and not list(wd.glob("work/**/.*tmp*"))
    # nothing left to do
    r = _run(wd, *targets, "-n")
    assert "Nothing to be done" in r.stdout + r.stderr

    # each rule depends on the config sections that shape its output: an edit elsewhere re-trains nothing
    def planned(edit: dict) -> dict[str, int]:
        overlay = wd / "edit.yaml"
        overlay.write_text(yaml.safe_dump(edit))
        cmd = snakemake_cmd(wd, *targets, "-n", overlays=(overlay,))
        r = subprocess.run(cmd, cwd=wd, env=SNAKEMAKE_ENV, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
        return _jobs(r)

    for edit, rerun in (
        ({"record": {"point_stride": 4}}, "record"),
        ({"metrics": {"phys_threshold": 0.02}}, "evaluate"),
    ):
        jobs = planned(edit)
        assert rerun in jobs and "train" not in jobs, (edit, jobs)
    jobs = planned({"rewards": {"torque_weight": 5.0}})
    assert jobs.get("train") == 2, jobs
    # a new synth object (a user's mesh file) re-makes none of the captures already there; a
    # setting the box's captures use re-makes them
    assert planned({"synth": {"objects": {"jar": {"mesh": "jar.stl", "mesh_units": "mm"}}}}) == {}
    assert planned({"synth": {"motion": {"grasps": "planner"}}}).get("synth") == 2

    # hoic live on the demo capture with the trained policy, as fast as it goes
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hoic.cli",
            "--config",
            str(wd / "config.yaml"),
            "live",
            str(wd / "raw" / "box" / "test_000"),
            "--work",
            str(wd / "work" / "box"),
            "--fast",
            "--out",
            str(wd / "live.json"),
        ],
        cwd=wd,
        env=SNAKEMAKE_ENV,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "FPS" in r.stdout and "delay" in r.stdout
    live = yaml.safe_load((wd / "live.json").read_text())
    assert live["refined"] > 0 and live["fps"] > 0 and np.isfinite(live["delay_ms_mean"])
