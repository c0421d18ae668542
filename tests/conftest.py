"""Shared fixtures (builders are in builders.py)."""

from __future__ import annotations

import os

# One OpenMP thread, as every stage and `hoic` command sets before open3d loads: its multi-threaded
# ICP reductions are not bit-reproducible, and tests compare two trackings of one capture bit for
# bit. Set here because a test module may import open3d (hoic.object) before hoic.tracking does.
os.environ.setdefault("OMP_NUM_THREADS", "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
from builders import write_object_yaml, write_tiny_capture


@pytest.fixture
def tiny_object(tmp_path) -> Path:
    """raw/<obj>/ with a valid object.yaml and one valid 3-frame capture ``cap_000``."""
    obj = tmp_path / "raw" / "thing"
    write_object_yaml(obj)
    write_tiny_capture(obj / "cap_000")
    return obj


def pytest_collection_modifyitems(config, items):
    """The slow end-to-end tests first: with the suite spread over the cores (pytest-xdist), a long
    test started last would run alone at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
