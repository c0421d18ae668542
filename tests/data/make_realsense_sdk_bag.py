"""Writes tests/data/realsense_sdk_2.55.bag with librealsense's own recorder (a software device), the
layout a RealSense Viewer of that SDK writes: file version 4, "Depth_Units", tf/<reference>, 4 bytes
after each Image's pixels. Not run by the tests (they read the committed file); to re-make it:

    pip install --target /tmp/rs255 "pyrealsense2<2.56" libusb-package   # 2.56+ records .db3 only
    ln -s /tmp/rs255/libusb_package/libusb-1.0.so /tmp/rs255/libusb-1.0.so.0
    PYTHONPATH=/tmp/rs255 LD_LIBRARY_PATH=/tmp/rs255 python tests/data/make_realsense_sdk_bag.py

The scene (``scene()``, shared with tests/test_import.py): a wall 0.6 m away with a box at 0.45 m,
seen by a 32x24 depth camera and a 40x30 colour camera 5 cm to its right, 4 frames at 30 fps.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).with_name("realsense_sdk_2.55.bag")
DEPTH_K = (32, 24, 30.0, 30.5, 15.5, 11.5)  # width, height, fx, fy, cx, cy
COLOR_K = (40, 30, 38.0, 37.5, 20.1, 14.6)
BASELINE_M = 0.05
DEPTH_UNIT_M = 0.0001
FRAMES = 4


def scene() -> tuple[np.ndarray, np.ndarray]:
    """(depth uint16 in DEPTH_UNIT_M, colour RGB) of every frame."""
    depth = np.full((24, 32), 6000, np.uint16)
    depth[8:15, 10:20] = 4500
    v, u = np.mgrid[0:30, 0:40]
    color = np.stack([u * 6, v * 8, (u + v) * 3], axis=-1).astype(np.uint8)
    return depth, color


def main() -> None:
    import pyrealsense2 as rs

    def intrinsics(w, h, fx, fy, cx, cy):
        i = rs.intrinsics()
        i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = w, h, fx, fy, cx, cy
        i.model, i.coeffs = rs.distortion.none, [0.0] * 5
        return i

    def stream(kind, uid, bpp, fmt, k):
        s = rs.video_stream()
        s.type, s.index, s.uid, s.fps, s.bpp, s.fmt = kind, 0, uid, 30, bpp, fmt
        s.width, s.height, s.intrinsics = k[0], k[1], intrinsics(*k)
        return s

    dev = rs.software_device()
    dev.register_info(rs.camera_info.name, "software device (tests/data/make_realsense_sdk_bag.py)")
    dev.register_info(rs.camera_info.serial_number, "000000000000")
    sensors = [dev.add_sensor("Stereo Module"), dev.add_sensor("RGB Camera")]
    profiles = [
        sensors[0].add_video_stream(stream(rs.stream.depth, 0, 2, rs.format.z16, DEPTH_K)),
        sensors[1].add_video_stream(stream(rs.stream.color, 1, 3, rs.format.rgb8, COLOR_K)),
    ]
    sensors[0].add_read_only_option(rs.option.depth_units, DEPTH_UNIT_M)
    e = rs.extrinsics()
    e.rotation, e.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [BASELINE_M, 0, 0]
    profiles[0].register_extrinsics_to(profiles[1], e)
    OUT.unlink(missing_ok=True)
    recorder = rs.recorder(str(OUT), dev)
    recorded = recorder.query_sensors()
    queue = rs.frame_queue(100)
    for s, p in zip(recorded, profiles, strict=True):
        s.open(p)
        s.start(queue)
    depth, color = scene()
    for i in range(FRAMES):
        for s, p, img, bpp in ((sensors[0], profiles[0], depth, 2), (sensors[1], profiles[1], color, 3)):
            f = rs.software_video_frame()
            f.pixels, f.stride, f.bpp = img, img.shape[1] * bpp, bpp
            f.timestamp, f.frame_number = 1000.0 + i * 1000.0 / 30, i
            f.domain, f.profile = rs.timestamp_domain.hardware_clock, p.as_video_stream_profile()
            s.on_video_frame(f)
        time.sleep(0.03)
    time.sleep(0.2)
    for s in recorded:
        s.stop()
        s.close()
    del recorded, recorder  # the file is complete once the recorder is gone
    print(OUT)


if __name__ == "__main__":
    main()
