"""Shared fixtures (builders are in builders.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from builders import write_object_yaml, write_tiny_capture


@pytest.fixture
def tiny_object(tmp_path) -> Path:
    """raw/<obj>/ with a valid object.yaml and one valid 3-frame capture ``cap_000``."""
    obj = tmp_path / "raw" / "thing"
    write_object_yaml(obj)
    write_tiny_capture(obj / "cap_000")
    return obj
