"""Builders for the synthetic-capture tests: a demo object folder and the config's synth section."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hoic import config as config_mod
from hoic.synth.objects import make_mesh

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def synth_cfg() -> dict:
    """The synth section of the project's config.yaml (validated, defaults filled)."""
    return config_mod.load(ROOT / "config.yaml")["synth"]


def make_demo_object(raw: Path, name: str = "box", mass: float = 0.021) -> Path:
    """raw/<name>/ with object.yaml and the procedural mesh.obj, as the demo_mesh rule makes it."""
    obj = raw / name
    obj.mkdir(parents=True, exist_ok=True)
    ext = {"box": (39, 61, 106), "bottle": (65, 67, 131), "banana": (41, 73, 191)}[name]
    make_mesh(name, ext).export(obj / "mesh.obj")
    (obj / "object.yaml").write_text(
        yaml.safe_dump(
            {
                "name": name,
                "mass": mass,
                "mesh": "mesh.obj",
                "test_captures": ["clip"],  # the capture short_capture generates
                "color_hints": {"object_rgb": [200, 60, 45], "hand_rgb": [205, 155, 125]},
            }
        )
    )
    return obj


@pytest.fixture(scope="session")
def short_capture(tmp_path_factory, synth_cfg) -> Path:
    """One generated 1-second box capture (the protocol's still, open hand)."""
    from hoic.synth.generate import generate_capture

    raw = tmp_path_factory.mktemp("raw")
    obj = make_demo_object(raw)
    generate_capture(obj, "clip", 1.0, 7, **synth_cfg)
    return obj / "clip"


def files_bytes(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def demo_object():
    """``make_demo_object`` for tests that need a fresh raw/<object>/."""
    return make_demo_object


@pytest.fixture
def read_tree():
    """``files_bytes``: relative path -> bytes of every file under a folder."""
    return files_bytes
