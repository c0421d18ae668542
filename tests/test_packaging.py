"""Packaging facts that a fresh clone depends on."""

from __future__ import annotations

import re
import shutil
import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def _norm(req: str) -> str:
    return re.sub(r"\s+", "", req).lower()


def test_conda_env_pins_match_pyproject():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    env = yaml.safe_load((ROOT / "envs" / "hoic.yaml").read_text())
    pip = next(d["pip"] for d in env["dependencies"] if isinstance(d, dict) and "pip" in d)
    assert sorted(map(_norm, pip)) == sorted(map(_norm, deps))
    py = [d for d in env["dependencies"] if isinstance(d, str) and d.startswith("python=")]
    assert py == ["python=3.11"]


def test_torch_is_pinned_to_the_cpu_wheel_version():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert "torch==2.13.0" in map(_norm, deps)
    assert 'pip install -q "torch==2.13.0"' in (ROOT / "scripts" / "setup.sh").read_text()


def test_ci_runs_exactly_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"```bash\n(.*?)```", readme, re.S).group(1)
    commands = [line for line in block.splitlines() if line.strip() and not line.startswith("#")]
    assert len(commands) == 2, commands
    ci = (ROOT / ".ci" / "run").read_text()
    assert commands[1] in ci.splitlines()
    assert "snakemake -c2 results/box/metrics.csv" in commands[0]


def test_wheel_ships_every_module_the_mjcf_and_schema(tmp_path):
    """A wheel built from the checkout holds every hoic module and the data files it reads at run
    time (a user's pip install has no checkout beside it), and nothing of tests/ or stages/."""
    import subprocess
    import sys
    import zipfile

    src = tmp_path / "src"  # a copy: building writes build/ and *.egg-info beside the sources
    skip = (
        ".git",
        ".venv",
        "raw",
        "work",
        "results",
        "logs",
        ".snakemake",
        "build",
        "*.egg-info",
        "__pycache__",
    )
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*skip))
    wheel_cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
    r = subprocess.run([*wheel_cmd, "-w", str(tmp_path / "dist"), str(src)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    (wheel,) = (tmp_path / "dist").glob("hoic-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "hoic").rglob("*.py")}
    assert modules <= names, sorted(modules - names)
    assert {"hoic/hand/hand.xml", "hoic/config.schema.yaml"} <= names
    assert not any(n.startswith(("tests/", "stages/")) for n in names)
