"""Cluster runs (docs/cluster.md): the resources of every rule
(hoic/resources.py), the SLURM profile planning the whole DAG, and the tiny profile's first jobs
submitted through the cluster-generic executor to this machine (profiles/local-cluster)."""

from __future__ import annotations

import copy
import inspect
import re
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml
from builders import REPO, SNAKEMAKE_ENV, TINY_CONFIG, dag_jobs, snakemake_workdir

from hoic.config import validate
from hoic.resources import MEASURED, rule_resources, summarise_benchmarks


def _config(*overlays: Path) -> dict:
    """config.yaml with --configfile overlays, as the Snakefile sees it (merged, validated)."""
    from snakemake.utils import update_config

    cfg = yaml.safe_load((REPO / "config.yaml").read_text())
    for p in overlays:
        update_config(cfg, yaml.safe_load(p.read_text()))
    validate(cfg)
    return cfg


def _evaluate(rule: str, cfg: dict, wildcards: dict, threads: int = 1, attempt: int = 1) -> dict:
    """rule_resources() as Snakemake evaluates it for one job."""
    args = {"wildcards": SimpleNamespace(**wildcards), "threads": threads, "attempt": attempt}
    out = {}
    for name, v in rule_resources(rule, cfg).items():
        out[name] = v(**{p: args[p] for p in inspect.signature(v).parameters}) if callable(v) else v
    return out


def _jobs(output: str) -> list[dict]:
    """The job blocks of Snakemake's output: rule, wildcards, threads, resources."""
    jobs, job = [], None
    for line in output.splitlines():
        if m := re.match(r"(?:local)?rule (\w+):$", line):
            job = {"rule": m.group(1), "wildcards": {}, "threads": 1, "resources": {}}
            jobs.append(job)
        elif job is not None and (m := re.match(r"    (wildcards|resources|threads): (.*)$", line)):
            key, text = m.groups()
            if key == "threads":
                job["threads"] = int(text)
            else:
                job[key] = dict(item.split("=", 1) for item in text.split(", "))
        elif not line.startswith("    "):
            job = None
    return jobs


def test_every_rule_has_resources_from_the_table():
    """Each rule of the Snakefile (but the target rule all) has a resources: block of its own, and
    the table names where each number came from."""
    text = "".join(p.read_text() for p in [REPO / "Snakefile", *sorted((REPO / "rules").glob("*.smk"))])
    rules = set(re.findall(r"^rule (\w+):", text, re.M)) - {"all"}
    with_resources = set(re.findall(r'rule_resources\("(\w+)", config\)', text))
    assert rules == with_resources, rules ^ with_resources
    assert rules <= set(MEASURED), rules - set(MEASURED)
    assert all(origin for *_, origin in MEASURED.values())


def test_resources_scale_with_the_job():
    cfg = _config()
    demo = _evaluate("train", cfg, {"obj": "box"}, threads=2)
    assert 30 <= demo["runtime"] <= 60 and demo["mem_mb"] >= 1000  # 834 s measured, x 3
    paper = copy.deepcopy(cfg)
    paper["train"]["profile"] = "paper"
    big = _evaluate("train", paper, {"obj": "box"}, threads=8)
    assert big["runtime"] > 50 * demo["runtime"] and big["mem_mb"] > demo["mem_mb"]  # 200 M samples, 512 envs
    assert _evaluate("train", paper, {"obj": "box"}, threads=16)["runtime"] < big["runtime"]
    retry = _evaluate("train", cfg, {"obj": "box"}, threads=2, attempt=2)
    assert retry == {"mem_mb": 2 * demo["mem_mb"], "runtime": 2 * demo["runtime"]}
    # synth: the capture's seconds; a short capture still asks for the 5-minute floor
    tiny = _config(TINY_CONFIG)
    assert _evaluate("synth", tiny, {"demo": "box", "cap": "test_000"})["runtime"] == 5
    assert _evaluate("synth", cfg, {"demo": "box", "cap": "train_000"})["runtime"] >= 10
    # a GPU for training with the warp backend (not on its CPU device), none with MuJoCo's C engine
    assert "gpu" not in demo
    gpu = copy.deepcopy(cfg)
    gpu["env"]["backend"] = "warp"
    assert _evaluate("train", gpu, {"obj": "box"})["gpu"] == 1
    assert _evaluate("train_ablation", gpu, {"obj": "box", "variant": "n1"})["gpu"] == 1
    gpu["env"]["warp_device"] = "cpu"
    assert "gpu" not in _evaluate("train", gpu, {"obj": "box"})


def test_benchmark_summary(tmp_path):
    header = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"
    runs = (("track/box/a", 30.5, 600.0), ("track/box/b", 40.0, 500.0), ("object/box", 99.0, 1418.4))
    for rel, s, rss in runs:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        row = f"{s}\t0:00:30\t{rss}\t1\t1\t1\t0\t0\t50\t10\n"
        (tmp_path / f"{rel}.benchmark.tsv").write_text(header + row)
    assert summarise_benchmarks(tmp_path) == {"track": (2, 40.0, 600.0), "object": (1, 99.0, 1418.4)}


def _snakemake(wd: Path, *args: str, env: dict | None = None, timeout: float = 300):
    cmd = [sys.executable, "-m", "snakemake", *args, "-d", str(wd), "-s", str(wd / "Snakefile")]
    r = subprocess.run(cmd, cwd=wd, env=env or SNAKEMAKE_ENV, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
    return r.stdout + r.stderr


def test_slurm_profile_plans_the_whole_dag(tmp_path):
    """`snakemake --profile profiles/slurm -n results/box/metrics.csv` (no sbatch needed for a dry
    run): every job of the demo configuration's DAG with the resources of its rule, the partition
    from the environment."""
    wd = snakemake_workdir(tmp_path)
    env = {**SNAKEMAKE_ENV, "HOIC_SLURM_PARTITION": "hoic_test"}
    env.pop("HOIC_SLURM_ACCOUNT", None)
    profile = str(REPO / "profiles" / "slurm")
    out = _snakemake(wd, "--profile", profile, "-n", "results/box/metrics.csv", env=env)
    assert "Using profile" in out and "profiles/slurm" in out
    stats, jobs = dag_jobs(out), _jobs(out)
    assert sum(stats.values()) == len(jobs) > 40, (stats, len(jobs))
    assert {"synth", "track", "object", "train", "refine", "evaluate", "record", "metrics"} <= set(stats)
    cfg = _config()
    for job in jobs:
        res = job["resources"]
        assert res["slurm_partition"] == "hoic_test" and res["slurm_account"] == "", job
        want = _evaluate(job["rule"], cfg, job["wildcards"], job["threads"])
        assert {k: int(res[k]) for k in ("mem_mb", "runtime")} == want, job
        assert "gpu" not in res


@pytest.mark.slow  # 35-50 s on the loaded 2-core machine
def test_local_cluster_profile_runs_jobs_through_the_submit_script(tmp_path):
    """The cluster path without a cluster: the tiny profile's box test capture made and validated
    through cluster-generic, each job "submitted" to this machine by profiles/local-cluster/submit.sh."""
    wd = snakemake_workdir(tmp_path)
    targets = ("raw/box/test_000/intrinsics.json", "work/box/test_000/validated.txt")
    profile = str(REPO / "profiles" / "local-cluster")
    t0 = time.time()
    out = _snakemake(wd, "--profile", profile, *targets, "--configfile", str(TINY_CONFIG))
    took = time.time() - t0
    assert all((wd / t).is_file() for t in targets)
    assert (wd / "work/box/test_000/validated.txt").read_text() == "raw/box/test_000: ok\n"
    submitted = re.findall(r"Submitted job \d+ with external jobid '(\d+)'", out)
    assert len(submitted) == 3, out[-3000:]
    # the submit script's job logs: each job's rule and the resources it was submitted with
    cfg = _config(TINY_CONFIG)
    wildcards = {"demo_mesh": {"demo": "box"}, "synth": {"demo": "box", "cap": "test_000"},
                 "validate_capture": {"obj": "box", "cap": "test_000"}}  # fmt: skip
    seen = {}
    for jobid in submitted:
        log = (wd / ".snakemake" / "local-cluster" / f"{jobid}.log").read_text()
        first = dict(kv.split("=", 1) for kv in log.splitlines()[0].split())
        seen[first["rule"]] = {k: int(first[k]) for k in ("mem_mb", "runtime")}
        assert "Finished jobid" in log or "steps (100%) done" in log, log[-2000:]
    assert seen == {rule: _evaluate(rule, cfg, w) for rule, w in wildcards.items()}
    # the rules' own logs and the benchmark, written by the jobs
    for rel in ("logs/demo_mesh/box.log", "logs/synth/box/test_000.log", "logs/validate/box/test_000.log"):
        assert (wd / rel).is_file(), rel
    assert (wd / "logs/synth/box/test_000.benchmark.tsv").read_text().startswith("s\t")
    print(f"local-cluster run: {took:.0f} s")
