"""Shared test builders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hoic.capture import Intrinsics, write_json, write_png


def write_tiny_capture(root: Path, n: int = 3, w: int = 64, h: int = 48, seed: int = 0) -> Path:
    """A valid capture of ``n`` frames of random colour and depth (1 mm units) in ``root``."""
    rng = np.random.default_rng(seed)
    intr = Intrinsics(w, h, 60.0, 60.0, w / 2 - 0.5, h / 2 - 0.5, 1000.0, 30.0, np.eye(4))
    write_json(root / "intrinsics.json", intr.to_json())
    for i in range(n):
        write_png(root / "color" / f"{i:06d}.png", rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
        write_png(root / "depth" / f"{i:06d}.png", rng.integers(400, 900, (h, w), dtype=np.uint16))
    return root


def write_object_yaml(obj_dir: Path, **overrides) -> Path:
    data = {
        "name": obj_dir.name,
        "mass": 0.02,
        "color_hints": {"object_rgb": [200, 50, 40]},
        "test_captures": ["cap_000"],
    }
    data.update(overrides)
    obj_dir.mkdir(parents=True, exist_ok=True)
    (obj_dir / "object.yaml").write_text(yaml.safe_dump(data))
    return obj_dir / "object.yaml"


@pytest.fixture
def tiny_object(tmp_path) -> Path:
    """raw/<obj>/ with a valid object.yaml and one valid 3-frame capture ``cap_000``."""
    obj = tmp_path / "raw" / "thing"
    write_object_yaml(obj)
    write_tiny_capture(obj / "cap_000")
    return obj
