"""Shared clips of the tracking tests (rendered once per session)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

import clips  # noqa: E402


@pytest.fixture(scope="session")
def box_clip(tmp_path_factory) -> Path:
    """raw/box/clip_000: 30 frames of the protocol start and a hand + box motion (the box turns by
    170 degrees, so its model is seen from several sides), with labels."""
    return clips.write_clip(tmp_path_factory.mktemp("raw"), n=30, turn=3.0)


@pytest.fixture(scope="session")
def tracked_clip(box_clip, tmp_path_factory) -> dict:
    """The clip tracked with the default config (track.npz, fusion.npz and the summary)."""
    from hoic import config
    from hoic.capture import load_object_yaml
    from hoic.tracking.track import track_capture

    cfg = config.load(Path(__file__).parents[2] / "config.yaml")
    cfg["tracking"]["fusion_every"] = 1  # a short clip: keep every frame for the object model
    out = tmp_path_factory.mktemp("work")
    summary = track_capture(
        box_clip,
        load_object_yaml(box_clip.parent),
        out / "track.npz",
        out / "fusion.npz",
        seed=0,
        **cfg["tracking"],
    )
    return {"capture": box_clip, "track": out / "track.npz", "fusion": out / "fusion.npz", "summary": summary}
