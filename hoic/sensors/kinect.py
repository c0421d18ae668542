"""Azure Kinect .mkv through open3d's ``AzureKinectMKVReader``: colour (RGB) and depth transformed to
the colour camera by the Azure Kinect SDK, depth in millimetres, the colour camera's intrinsics from
the recording's calibration. open3d loads the SDK (libk4a, libk4arecord 1.4) at run time, so the SDK
must be installed. The reader gives no frame timestamps: the frame rate is the device rate (5, 15 or
30 fps) nearest to captures / recording length.
"""

from __future__ import annotations

import json
import re
import tempfile
from pathlib import Path

import numpy as np

from hoic.capture import CaptureError, Intrinsics
from hoic.sensors import Recording

DEVICE_FPS = (5.0, 15.0, 30.0)


def open_mkv(path: Path) -> Recording:
    import open3d as o3d

    reader = o3d.io.AzureKinectMKVReader()
    try:
        ok = reader.open(str(path))
    except RuntimeError as e:
        why = re.sub(r"\x1b\[[0-9;]*m|\[Open3D Error\] \(.*?\) \S+:\d+: ", "", str(e)).strip()
        raise CaptureError(
            [f"{path}: cannot read Azure Kinect recordings here: open3d's AzureKinectMKVReader needs the "
             f"Azure Kinect Sensor SDK (libk4a, libk4arecord 1.4) installed ({why})"]
        ) from None  # fmt: skip
    if not ok:
        raise CaptureError(
            [f"{path}: open3d's AzureKinectMKVReader cannot open it (no Azure Kinect recording?)"]
        )
    meta = reader.get_metadata()
    with tempfile.TemporaryDirectory() as tmp:  # the calibration is exposed only through this JSON
        o3d.io.write_azure_kinect_mkv_metadata(f"{tmp}/meta.json", meta)
        m = json.loads(Path(f"{tmp}/meta.json").read_text())
    k = m["intrinsic_matrix"]  # column-major
    intr = Intrinsics(int(m["width"]), int(m["height"]), k[0], k[4], k[6], k[7], 1000.0)
    rec = Recording(path, "Azure Kinect .mkv", intr, "the recording's colour calibration", iter(()))
    rec.pairs = _frames(reader, rec, int(m["stream_length_usec"]))
    return rec


def _frames(reader, rec: Recording, length_us: int):
    i = 0
    try:
        while not reader.is_eof():
            rgbd = reader.next_frame()
            if rgbd is None:  # a capture without a colour or a depth image
                rec.dropped.append(f"capture {i}: no colour or no depth image")
            else:
                depth = np.asarray(rgbd.depth)
                yield None, np.asarray(rgbd.color)[..., :3], depth.reshape(depth.shape[:2]), f"capture {i}"
            i += 1
    finally:
        reader.close()
    rate = i / (length_us * 1e-6) if length_us > 0 else 30.0
    rec.fps = min(DEVICE_FPS, key=lambda f: abs(f - rate))
    rec.notes.append(
        f"{i} captures in {length_us * 1e-6:.3f} s: {rec.fps:g} fps (the nearest Azure Kinect rate)"
    )
