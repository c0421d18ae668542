"""Cluster resources of every Snakefile rule: ``mem_mb`` and ``runtime`` (minutes), as the SLURM
executor submits them (profiles/slurm; docs/cluster.md).

One table, ``MEASURED``: the largest wall time and RSS of each rule in a demo-profile run on the
project's loaded 2-core machine (``logs/<rule>/**/*.benchmark.tsv``, summarised by
``python -m hoic.resources logs``; rules without a benchmark were timed once by hand or are
estimates, marked so). ``rule_resources()`` turns it into requests with a margin:

- ``mem_mb``: 1.5 x RSS + 500 MB (the Snakemake process that wraps the job in its allocation),
  rounded up to 500 MB, at least 1000 MB;
- ``runtime``: 3 x the wall time, rounded up to 5 minutes, at least 5 minutes; synth scales with
  the capture's seconds, train with the train profile's samples and the job's threads;

both times the attempt (a job retried after running out of time or memory asks for more).
Resources are not params: editing this file re-runs nothing.
"""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

# rule -> (wall s, RSS MB, origin). Demo profile: 640x480 captures of 30 s (900 frames).
MEASURED: dict[str, tuple[float, float, str]] = {
    "demo_mesh": (5, 470, "timed by hand: a mesh file's voxel repair (the test mug); a procedural mesh: 1 s"),
    "synth": (229, 722, "benchmark, 21 captures of 25-30 s: 7.6 s per capture second"),
    "validate_capture": (11, 52, "timed by hand: every frame of a 900-frame capture decoded"),
    "validate_raw": (1, 100, "estimate: object.yaml and the capture list, no pixels"),
    "track": (40, 599, "benchmark, 21 captures"),
    "object": (136, 4928, "benchmark, 3 objects (CoACD; the banana is the largest)"),
    "kinematic": (150, 530, "timed by hand: the refit of a 600-750-frame capture, 10-44 s (150 on a busy machine)"),
    "align_true": (7, 408, "timed by hand: the box"),
    "heuristic": (16, 437, "benchmark, 21 captures"),
    "ground_truth_object": (136, 4928, "estimate: CoACD on the true mesh, as rule object"),
    "package": (2, 700, "estimate: the log's time stamps (about 1 s for 6 captures)"),
    "train": (834, 535, "benchmark, 4 trainings (2 of them ablation variants): demo profile, 2 threads"),
    "train_ablation": (834, 535, "as train"),
    "refine": (18, 393, "benchmark, 2 test captures"),
    "refine_ablation": (18, 393, "as refine"),
    "ablation": (5, 300, "estimate: a table and a plot"),
    "evaluate": (68, 386, "benchmark, 8 evaluations"),
    "record": (34, 323, "benchmark, 2 recordings"),
    "metrics": (5, 300, "estimate: a table and a plot"),
}

SYNTH_SECONDS = 30.0  # capture length of the synth measurement (s)
TRAIN_SAMPLES = 750_000  # samples of the train measurement (the demo profile), at 2 threads
TRAIN_EFFICIENCY = 0.5  # assumption: t threads run like 0.5 t cores (measured: 2 threads ~ 1 core busy)
TRAIN_MB_PER_ENV = 4.0  # assumption: memory beyond the demo profile's 64 envs, per env
# A cluster job's threads where a rule would take every core of the machine (rule train): a
# cluster run gives no total; override with the profile's set-threads.
CLUSTER_THREADS = {"train": 8, "train_ablation": 8}
MEM_MARGIN, MEM_OVERHEAD_MB, TIME_MARGIN = 1.5, 500, 3.0


def _round_up(x: float, step: int) -> int:
    return int(math.ceil(x / step - 1e-9) * step)


def _mem(rss_mb: float) -> int:
    return max(1000, _round_up(MEM_MARGIN * rss_mb + MEM_OVERHEAD_MB, 500))


def _minutes(seconds: float) -> int:
    return max(5, _round_up(TIME_MARGIN * seconds / 60.0, 5))


def _train_profile(config: dict) -> dict:
    return config["train"]["profiles"][config["train"]["profile"]]


def train_seconds(config: dict, threads: int) -> float:
    """Expected wall time of one training (no margin): the measured time per sample (1.1 ms at 2
    threads, where the loaded machine gave about one core) times the profile's samples, sped up
    by ``threads`` at TRAIN_EFFICIENCY."""
    samples = _train_profile(config)["samples"]
    return MEASURED["train"][0] * samples / TRAIN_SAMPLES / max(1.0, TRAIN_EFFICIENCY * threads)


def rule_resources(rule: str, config: dict) -> dict:
    """The ``resources:`` of a Snakefile rule: plain numbers, or functions of the job's wildcards,
    threads and attempt (Snakemake passes the ones a function names)."""
    wall, rss, _ = MEASURED[rule]
    mem = _mem(rss)
    out: dict = {"mem_mb": lambda wildcards, attempt: mem * attempt}
    if rule == "synth":
        per_second = wall / SYNTH_SECONDS
        out["runtime"] = lambda wildcards, attempt: (
            _minutes(per_second * config["synth"]["captures"][wildcards.cap]) * attempt
        )
    elif rule in ("train", "train_ablation"):
        envs = _train_profile(config)["num_envs"]
        mem = _mem(rss + TRAIN_MB_PER_ENV * max(0, envs - 64))
        out["mem_mb"] = lambda wildcards, attempt: mem * attempt
        out["runtime"] = lambda wildcards, threads, attempt: (
            max(10, _minutes(train_seconds(config, threads))) * attempt
        )
        # the warp backend trains on a GPU unless it is told to use the CPU
        env = config.get("env", {})
        if env.get("backend", "mujoco") == "warp" and env.get("warp_device", "auto") != "cpu":
            out["gpu"] = 1
    else:
        runtime = _minutes(wall)
        out["runtime"] = lambda wildcards, attempt: runtime * attempt
    return out


def summarise_benchmarks(logs: Path) -> dict[str, tuple[int, float, float]]:
    """rule -> (files, largest wall s, largest max_rss MB) of ``logs/<rule>/**/*.benchmark.tsv``."""
    out: dict[str, tuple[int, float, float]] = {}
    for path in sorted(Path(logs).glob("*/**/*.benchmark.tsv")):
        rule = path.relative_to(logs).parts[0]
        with path.open() as f:
            rows = list(csv.DictReader(f, delimiter="\t"))
        for row in rows:
            n, s, rss = out.get(rule, (0, 0.0, 0.0))
            out[rule] = (n + 1, max(s, float(row["s"])), max(rss, float(row["max_rss"])))
    return out


def main(argv: list[str]) -> None:
    """``python -m hoic.resources logs``: the benchmark summary beside MEASURED."""
    logs = Path(argv[0] if argv else "logs")
    found = summarise_benchmarks(logs)
    print(f"{'rule':20} {'runs':>4} {'max s':>8} {'max MB':>8}   MEASURED (s, MB)")
    for rule in sorted(set(found) | set(MEASURED)):
        n, s, rss = found.get(rule, (0, float("nan"), float("nan")))
        m = MEASURED.get(rule)
        print(f"{rule:20} {n:4d} {s:8.1f} {rss:8.0f}   {m[:2] if m else 'missing'}")


if __name__ == "__main__":
    main(sys.argv[1:])
