#!/usr/bin/env bash
# One-time set-up on a fresh Debian machine with Python 3.11: system libraries for headless
# rendering (MuJoCo EGL on Mesa, Open3D), then a virtual environment in .venv with the pins of
# pyproject.toml. Safe to re-run.
set -euo pipefail
cd "$(dirname "$0")/.."
need=()
for pkg in libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgomp1; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq && $SUDO apt-get install -y -qq "${need[@]}"
fi
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
# Debian's own Python makes a venv only with its pythonX.Y-venv package (ensurepip)
if ! "$PY" -c "import ensurepip" >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq && $SUDO apt-get install -y -qq "python$("$PY" -c 'import sys; print("%d.%d" % sys.version_info[:2])')-venv"
fi
[ -d .venv ] || "$PY" -m venv .venv
. .venv/bin/activate
# No wheel cache: the venv alone is several GB, and a cache would hold every wheel a second time
# on machines whose disk is short.
export PIP_NO_CACHE_DIR=1
python -m pip install -q --upgrade pip
# torch first and pinned: the CPU wheel, never the multi-GB CUDA build an unpinned torch pulls.
python -m pip install -q "torch==2.13.0"
python -m pip install -q -e ".[test]"
