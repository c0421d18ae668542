"""Bad recordings for ``hoic import`` (issue 12): each ends with one message that names the file and
what is wrong, a non-zero exit, and no output: no capture folder, no temporary folder left."""

from __future__ import annotations

import json

import numpy as np
import pytest
from builders import write_tiny_capture
from recording_builders import frames_of, write_realsense_bag, write_stamped_folder, write_tum_folder

from hoic import cli


def _bag(tmp_path, **kw):
    colors, depths, c = frames_of(write_tiny_capture(tmp_path / "source", n=4))
    return write_realsense_bag(tmp_path / "rec.bag", kw.pop("colors", colors), kw.pop("depths", depths),
                               c.intrinsics.K, **kw)  # fmt: skip


def truncated_bag(tmp_path):
    bag = _bag(tmp_path)
    data = bag.read_bytes()
    bag.write_bytes(data[: len(data) * 2 // 3])  # a copy cut short: the index at the end is gone
    return bag, bag, [], ["truncated or damaged .bag"]


def bag_without_depth(tmp_path):
    bag = _bag(tmp_path, streams=("Color",))
    return bag, bag, [], ["no depth stream", "Color_0", "the import needs colour and depth"]


def bag_with_a_depth_frame_of_another_size(tmp_path):
    colors, depths, c = frames_of(write_tiny_capture(tmp_path / "source", n=4))
    depths[2] = depths[2][:24, :32].copy()
    bag = _bag(tmp_path, depths=depths)
    return bag, bag, [], ["Depth_0 frame 2", "image is 32x24 but its camera_info says 64x48"]


def folder_with_depth_of_another_size(tmp_path):
    colors, depths, c = frames_of(write_tiny_capture(tmp_path / "source", n=4))
    times = [1.0 + i / 30 for i in range(4)]
    rec = write_stamped_folder(tmp_path / "phone", colors, [d[:24, :32].copy() for d in depths], times, times)
    cam = rec / "intrinsics.json"
    cam.write_text(
        json.dumps({k: c.intrinsics.to_json()[k] for k in ("width", "height", "intrinsic_matrix")})
    )
    first = rec / "depth" / f"{times[0]:.6f}.png"
    return rec, first, [], ["depth is 32x24 but the colour camera is 64x48", "registered to colour"]


def folder_without_intrinsics(tmp_path):
    colors, depths, _ = frames_of(write_tiny_capture(tmp_path / "source", n=4))
    times = [1.0 + i / 30 for i in range(4)]
    rec = write_stamped_folder(tmp_path / "phone", colors, depths, times, times)
    return rec, rec / "intrinsics.json", [], ["missing", "--intrinsics"]


def row_major_intrinsics(tmp_path):
    colors, depths, c = frames_of(write_tiny_capture(tmp_path / "source", n=4))
    times = [1.0 + i / 30 for i in range(4)]
    rec = write_tum_folder(tmp_path / "tum", colors, depths, times, times)
    cam = tmp_path / "camera.json"
    cam.write_text(
        json.dumps({"width": 64, "height": 48, "intrinsic_matrix": [60, 0, 31.5, 0, 60, 23.5, 0, 0, 1]})
    )
    return rec, cam, ["--intrinsics", str(cam)], ["looks row-major"]


def tum_list_with_a_bad_line(tmp_path):
    colors, depths, c = frames_of(write_tiny_capture(tmp_path / "source", n=4))
    times = [1.0 + i / 30 for i in range(4)]
    rec = write_tum_folder(tmp_path / "tum", colors, depths, times, times)
    (rec / "rgb.txt").write_text((rec / "rgb.txt").read_text() + "1.2 rgb/a.png extra\n")
    cam = tmp_path / "camera.json"
    cam.write_text(
        json.dumps({k: c.intrinsics.to_json()[k] for k in ("width", "height", "intrinsic_matrix")})
    )
    return rec, rec / "rgb.txt", ["--intrinsics", str(cam)], ["line 7", "expected 'timestamp filename'"]


def depth_zero_everywhere(tmp_path):
    colors, depths, c = frames_of(write_tiny_capture(tmp_path / "source", n=4))
    bag = _bag(tmp_path, depths=[np.zeros_like(d) for d in depths])
    return bag, bag, [], ["0 usable colour/depth pair(s)", "depth is zero everywhere"]


def not_a_recording(tmp_path):
    f = tmp_path / "notes.txt"
    f.write_text("a recording, honest\n")
    return f, f, [], ["not a recording the import reads"]


CASES = {f.__name__: f for f in (truncated_bag, bag_without_depth, bag_with_a_depth_frame_of_another_size,
                                 folder_with_depth_of_another_size, folder_without_intrinsics,
                                 row_major_intrinsics, tum_list_with_a_bad_line, depth_zero_everywhere,
                                 not_a_recording)}  # fmt: skip


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_recording(tmp_path, capsys, case):
    rec, named, extra, words = CASES[case](tmp_path)
    obj = tmp_path / "raw" / "thing"
    obj.mkdir(parents=True)
    assert cli.main(["import", str(rec), str(obj / "cap"), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err, err
    assert err.startswith(f"error: {named}: "), err
    for w in words:
        assert w in err, f"{w!r} not in {err!r}"
    assert list(obj.iterdir()) == [], "the import left something behind"
