"""Wall time of the whole pipeline from nothing (issue: refinement, evaluation and recordings).

A fresh folder gets the Snakefile, rules/, stages/, envs/, config.yaml and the demo objects'
object.yaml
(what a fresh clone has), then ``snakemake -c<cores> results/<object>/metrics.csv`` runs in it
with this checkout's ``hoic`` on PYTHONPATH. Keys written to benchmarks/out/pipeline.json:

    demo_wall_s          the cold demo, config.yaml as it is (target <= 1800 s on 2 cores)
    tiny_wall_s          the same with the tiny profile (--tiny: tests/data/tiny_config.yaml)
    rule_<name>_s        seconds per rule, summed over its jobs (Snakemake benchmark: files;
                         rules without one are not listed)
    jobs, cores

--quick (under 60 s): no run; the DAG's job counts by a dry run and the per-rule seconds of the
last run recorded in this checkout's logs/ (if any). Long runs print Snakemake's progress.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = Path(__file__).parent / "out" / "pipeline.json"
TINY = ROOT / "tests" / "data" / "tiny_config.yaml"
sys.path.insert(0, str(ROOT / "tests"))
from builders import snakemake_workdir  # noqa: E402  (a checkout-like folder, as the pipeline test makes)


def rule_seconds(logs: Path) -> dict[str, float]:
    """rule -> summed wall seconds of logs/<rule>/**/*.benchmark.tsv."""
    out: dict[str, float] = defaultdict(float)
    for f in logs.glob("*/**/*.benchmark.tsv"):
        rule = f.relative_to(logs).parts[0]
        with open(f) as fh:
            for row in csv.DictReader(fh, delimiter="\t"):
                out[rule] += float(row["s"])
    return dict(out)


def snakemake(wd: Path, target: str, cores: int, *extra: str, capture: bool = False):
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        target,
        "-c",
        str(cores),
        "-d",
        str(wd),
        "-s",
        str(wd / "Snakefile"),
        *extra,
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(cmd, cwd=wd, env=env, capture_output=capture, text=True, check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="dry run + recorded times only (under 60 s)")
    ap.add_argument("--tiny", action="store_true", help="the tiny profile instead of the demo")
    ap.add_argument("--object", default="box")
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--keep", help="run in this folder and keep it (default: a temporary one)")
    args = ap.parse_args()
    target = f"results/{args.object}/metrics.csv"
    extra = ("--configfile", str(TINY)) if args.tiny else ()
    res: dict[str, float] = {"cores": float(args.cores)}
    with tempfile.TemporaryDirectory(prefix="hoic_bench_pipeline_") as tmp:
        wd = Path(args.keep) if args.keep else Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        snakemake_workdir(wd)
        dry = snakemake(wd, target, args.cores, "-n", *extra, capture=True).stdout
        jobs = [ln.split() for ln in dry.splitlines() if ln.startswith("total")]
        res["jobs"] = float(jobs[-1][1]) if jobs else float("nan")
        if args.quick:
            times = rule_seconds(ROOT / "logs")
        else:
            t0 = time.perf_counter()
            snakemake(wd, target, args.cores, *extra)
            res["tiny_wall_s" if args.tiny else "demo_wall_s"] = time.perf_counter() - t0
            times = rule_seconds(wd / "logs")
    res.update({f"rule_{k}_s": v for k, v in sorted(times.items())})
    prev = json.loads(OUT.read_text()) if OUT.is_file() else {}
    if args.quick:  # keep the numbers of the last real run
        res = {**prev, **res}
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps(res, indent=2))
    print(f"{'key':28s} {'value':>10s}")
    for k, v in res.items():
        print(f"{k:28s} {v:10.1f}" + ("  target <= 1800" if k == "demo_wall_s" else ""))
    print(f"-> {OUT}")


if __name__ == "__main__":
    main()
