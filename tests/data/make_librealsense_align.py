"""Writes tests/data/librealsense_align.npz: what librealsense's own playback and align (open3d's
``RSBagReader``) makes of two static-scene bags, the reference that tests/test_import.py compares the
import's depth registration and camera with. Not run by the tests: RSBagReader plays a bag back in real
time, drops frames on a busy machine and has crashed a CI run (SIGSEGV in ``next_frame``), so the tests
read the stored result. To re-make it (from the repository root, in the project's environment):

    .venv/bin/python tests/data/make_librealsense_align.py

Bags: ``registration`` (``registration_scene()``, written with tests/recording_builders.py: a 64x48
depth camera and an 80x60 colour camera 5 cm to its right) and ``sdk`` (realsense_sdk_2.55.bag, the bag
of librealsense's own recorder). Stored per bag: the aligned depth of the first frame returned and the
reader's metadata (width, height, fps, colour intrinsic matrix, depth scale).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
OUT = HERE / "librealsense_align.npz"
SDK_BAG = HERE / "realsense_sdk_2.55.bag"


def registration_scene() -> dict:
    """A wall 0.6 m away and a box at 0.45 m (depth in mm), the cameras' intrinsics and extrinsic."""
    depth = np.full((48, 64), 600, np.uint16)
    depth[15:30, 20:40] = 450
    color_from_depth = np.eye(4)
    color_from_depth[0, 3] = 0.05
    return dict(
        depth=depth,
        color=np.zeros((60, 80, 3), np.uint8),
        K_depth=np.array([[60.0, 0, 31.5], [0, 61.0, 23.5], [0, 0, 1]]),
        K_color=np.array([[76.0, 0, 40.2], [0, 75.0, 29.1], [0, 0, 1]]),
        color_from_depth=color_from_depth,
    )


def write_registration_bag(path: Path, frames: int = 10) -> Path:
    sys.path.insert(0, str(HERE.parent))
    from recording_builders import write_realsense_bag

    s = registration_scene()
    return write_realsense_bag(
        path, [s["color"]] * frames, [s["depth"]] * frames, s["K_color"], s["K_depth"], s["color_from_depth"]
    )


def librealsense_align(bag: Path, playbacks: int = 20) -> dict:
    """The first non-empty frame's aligned depth and the reader's metadata; a few playbacks because
    real-time playback may return no frame under load (every frame of these bags is the same)."""
    import open3d as o3d

    for _ in range(playbacks):
        reader = o3d.t.io.RSBagReader()
        if not reader.open(str(bag)):
            raise RuntimeError(f"RSBagReader could not open {bag}")
        m = reader.metadata
        frame = reader.next_frame()
        while frame.is_empty() and not reader.is_eof():
            frame = reader.next_frame()
        reader.close()
        if not frame.is_empty():
            return dict(
                depth=np.asarray(frame.depth)[..., 0].astype(np.uint16),
                size_fps=np.array([m.width, m.height, m.fps], float),
                K=np.asarray(m.intrinsics.intrinsic_matrix, float),
                depth_scale=float(m.depth_scale),
            )
    raise RuntimeError(f"RSBagReader returned no frame of {bag} in {playbacks} playbacks")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        bags = {"registration": write_registration_bag(Path(tmp) / "registration.bag"), "sdk": SDK_BAG}
        out = {f"{name}_{k}": v for name, bag in bags.items() for k, v in librealsense_align(bag).items()}
    np.savez_compressed(OUT, **out)
    print(f"wrote {OUT}: " + ", ".join(f"{k} {np.shape(v)}" for k, v in out.items()))


if __name__ == "__main__":
    main()
