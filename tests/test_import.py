"""``hoic import`` (issue 12): a synthetic capture written as a recording of each format and imported
back, compared frame by frame (pixels, intrinsics, timing); colour/depth pairing by timestamp with
drops and jitter; the Azure Kinect path with a stand-in for open3d's reader (no .mkv writer here)."""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d
import pytest
from builders import write_object_yaml, write_tiny_capture
from recording_builders import frames_of, write_realsense_bag, write_stamped_folder, write_tum_folder

from hoic import cli
from hoic.capture import CaptureError
from hoic.sensors import IMPORT_JSON, import_recording, pair_by_time

N = 12
DATA = Path(__file__).parent / "data"
SDK_BAG = DATA / "make_realsense_sdk_bag.py"  # and the bag it wrote
ALIGN = runpy.run_path(str(DATA / "make_librealsense_align.py"))  # librealsense's reference
ALIGN_NPZ = ALIGN["OUT"]


@pytest.fixture
def source(tmp_path):
    """A 12-frame 64x48 capture (random colour, depth 0.4-0.9 m in mm) and its frames."""
    cap = write_tiny_capture(tmp_path / "source", n=N, seed=3)
    colors, depths, c = frames_of(cap)
    return colors, depths, c.intrinsics


def run(*argv: str) -> int:
    return cli.main(list(map(str, argv)))


def imported(cap):
    colors, depths, c = frames_of(cap)
    return colors, depths, c.intrinsics, json.loads((cap / IMPORT_JSON).read_text())


def same_camera(a, b):
    return (a.width, a.height) == (b.width, b.height) and np.allclose(
        [a.fx, a.fy, a.cx, a.cy], [b.fx, b.fy, b.cx, b.cy]
    )


def camera_of(ref: dict):
    """The camera of a stored librealsense reference, as the Intrinsics fields compared."""
    from types import SimpleNamespace

    (w, h, _), K = ref["size_fps"], ref["K"]
    return SimpleNamespace(width=int(w), height=int(h), fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2])


def validates(obj, cap_name):
    write_object_yaml(obj, test_captures=[cap_name])
    return run("validate", obj) == 0


def test_realsense_bag_round_trip(tmp_path, source, capsys):
    colors, depths, intr = source
    times = [1.0 + i / 30 for i in range(N)]
    bag = write_realsense_bag(tmp_path / "rec.bag", colors, depths, intr.K, times_c=times, times_d=times)
    obj = tmp_path / "raw" / "thing"
    assert run("import", bag, obj / "cap_bag") == 0
    out = capsys.readouterr().out
    assert "12 frames from RealSense .bag" in out and "world frame: no world_from_camera" in out
    c2, d2, intr2, info = imported(obj / "cap_bag")
    assert len(c2) == N and all((a == b).all() for a, b in zip(colors, c2, strict=True))
    assert max(np.abs(a.astype(int) - b).max() for a, b in zip(depths, d2, strict=True)) <= 1  # mm
    assert same_camera(intr, intr2) and intr2.depth_scale == 1000.0 and intr2.fps == 30.0
    assert np.allclose(info["timestamps_s"], times, atol=1e-9) and info["dropped"] == []
    assert validates(obj, "cap_bag")


def librealsense(name: str) -> dict:
    """What librealsense's playback and align (open3d's RSBagReader) made of a bag, stored by
    tests/data/make_librealsense_align.py (live playback is real-time, drops frames under load and
    has crashed a CI run)."""
    with np.load(ALIGN_NPZ) as z:
        return {k[len(name) + 1 :]: z[k] for k in z.files if k.startswith(name + "_")}


def test_bag_depth_registration_agrees_with_librealsense_align(tmp_path):
    """Depth camera 64x48, colour camera 80x60 5 cm to its right: the box in front of the wall lands
    where librealsense's own align (open3d's RSBagReader) puts it, to its one extra edge pixel."""
    bag = ALIGN["write_registration_bag"](tmp_path / "r.bag")
    import_recording(bag, tmp_path / "raw" / "thing" / "cap")
    _, depths, c = frames_of(tmp_path / "raw" / "thing" / "cap")
    ref, scene = librealsense("registration"), ALIGN["registration_scene"]()
    assert same_camera(c.intrinsics, camera_of(ref)) and np.allclose(ref["K"], scene["K_color"])
    ours, theirs = depths[0].astype(int), ref["depth"].astype(int)
    both = (ours > 0) & (theirs > 0)
    assert both.mean() > 0.85 and (ours[both] == theirs[both]).mean() > 0.95
    for row in range(20, 35):  # the box's columns in the colour image (a wrong extrinsic: ~17 px off)
        a, b = np.nonzero(ours[row] == 450)[0], np.nonzero(theirs[row] == 450)[0]
        assert abs(a[0] - b[0]) <= 1 and abs(a[-1] - b[-1]) <= 1, (row, a, b)


def test_bag_written_by_librealsense(tmp_path):
    """A bag of librealsense 2.55's own recorder (tests/data/make_realsense_sdk_bag.py: file version 4,
    lz4 chunks, Depth_Units, tf/1, 4 bytes after each image): every frame, frame number 0 included,
    its camera and depth unit, and depth where librealsense's align puts it."""
    sdk = runpy.run_path(str(SDK_BAG))
    bag = sdk["OUT"]
    summary = import_recording(bag, tmp_path / "raw" / "thing" / "cap")
    colors, depths, c = frames_of(tmp_path / "raw" / "thing" / "cap")
    w, h, fx, fy, cx, cy = sdk["COLOR_K"]
    assert len(colors) == sdk["FRAMES"] and summary["dropped"] == []
    assert (c.intrinsics.width, c.intrinsics.height) == (w, h) and c.intrinsics.depth_scale == 10000.0
    assert np.allclose([c.intrinsics.fx, c.intrinsics.fy, c.intrinsics.cx, c.intrinsics.cy], [fx, fy, cx, cy])
    assert c.intrinsics.fps == 30.0 and all((im == sdk["scene"]()[1]).all() for im in colors)
    ref = librealsense("sdk")
    assert same_camera(c.intrinsics, camera_of(ref)) and abs(ref["depth_scale"] - 10000.0) < 1e-2
    ours, theirs = depths[0].astype(int), ref["depth"].astype(int)
    box = sdk["scene"]()[0].min()
    for row in np.nonzero((ours == box).any(axis=1))[0]:  # the box, 5 cm of baseline: ~4 px of parallax
        a, b = np.nonzero(ours[row] == box)[0], np.nonzero(theirs[row] == box)[0]
        assert abs(a[0] - b[0]) <= 1 and abs(a[-1] - b[-1]) <= 1, (row, a, b)


def test_bag_whose_frames_start_at_number_0_imports_every_frame(tmp_path, source):
    """The import reads bags itself (hoic/sensors/realsense.py): open3d's RSBagReader takes a
    frame for new only when its number differs from the last one's, starting from 0, so it never
    returns frame 0 (and its real-time playback drops frames on a busy machine)."""
    colors, depths, intr = source
    bag = write_realsense_bag(tmp_path / "rec.bag", colors, depths, intr.K, first_frame_number=0)
    import_recording(bag, tmp_path / "raw" / "thing" / "cap")
    c2, _, _, _ = imported(tmp_path / "raw" / "thing" / "cap")
    assert len(c2) == N and all((a == b).all() for a, b in zip(colors, c2, strict=True))


def test_tum_folder_round_trip(tmp_path, source):
    colors, depths, intr = source
    times = [1305031102.175304 + i / 30 for i in range(N)]
    rec = write_tum_folder(tmp_path / "tum", colors, depths, times, [t + 0.004 for t in times])
    cam = tmp_path / "camera.json"  # as open3d writes it
    pinhole = o3d.camera.PinholeCameraIntrinsic(intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy)
    assert o3d.io.write_pinhole_camera_intrinsic(str(cam), pinhole)
    obj = tmp_path / "raw" / "thing"
    assert run("import", rec, obj / "cap_tum", "--intrinsics", cam) == 0
    c2, d2, intr2, info = imported(obj / "cap_tum")
    assert len(c2) == N and all((a == b).all() for a, b in zip(colors, c2, strict=True))
    metres = [np.abs(a / 1000.0 - b / intr2.depth_scale).max() for a, b in zip(depths, d2, strict=True)]
    assert intr2.depth_scale == 5000.0 and max(metres) <= 1e-3
    assert same_camera(intr, intr2) and abs(intr2.fps - 30.0) < 0.01
    assert np.allclose(info["timestamps_s"], times, atol=1e-6) and info["dropped"] == []
    assert validates(obj, "cap_tum")


def test_folder_with_dropped_depth_and_jitter(tmp_path, source, capsys):
    """20 frames, colour and depth each +-5 ms off the 30 fps clock (up to 10 ms apart), one depth
    frame in 20 missing: 19 pairs, each of one source frame, and the unpaired colour frame named."""
    colors, depths, intr = source
    n = 20
    colors, depths = (colors * 2)[:n], (depths * 2)[:n]
    depths = [d.copy() for d in depths]
    for i, d in enumerate(depths):
        d[0, 0] = i + 1  # which source frame a depth image is
    rng = np.random.default_rng(1)
    tc = 100.0 + np.arange(n) / 30 + rng.uniform(-0.005, 0.005, n)
    td = 100.0 + np.arange(n) / 30 + rng.uniform(-0.005, 0.005, n)
    gone = 7
    rec = write_stamped_folder(
        tmp_path / "phone",
        colors,
        [d for i, d in enumerate(depths) if i != gone],
        tc,
        [t for i, t in enumerate(td) if i != gone],
        ext="jpg",
    )
    write_camera = o3d.camera.PinholeCameraIntrinsic(
        intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy
    )
    o3d.io.write_pinhole_camera_intrinsic(str(rec / "intrinsics.json"), write_camera)
    obj = tmp_path / "raw" / "thing"
    assert run("import", rec, obj / "cap_phone") == 0
    out = capsys.readouterr().out
    missing = rec / "color" / f"{tc[gone]:.6f}.jpg"
    assert f"dropped 1, pairing tolerance 20 ms:\n    {missing}: no depth frame within 20 ms" in out
    c2, d2, intr2, info = imported(obj / "cap_phone")
    kept = [i for i in range(n) if i != gone]
    assert len(c2) == n - 1 and info["dropped"] == [f"{missing}: no depth frame within 20 ms"]
    assert [int(d[0, 0]) - 1 for d in d2] == kept  # each colour frame with its own depth frame
    source_jpgs = sorted((rec / "color").iterdir())
    assert all((obj / "cap_phone" / "color" / f"{k:06d}.jpg").read_bytes() == source_jpgs[i].read_bytes()
               for k, i in enumerate(kept))  # fmt: skip
    assert np.allclose(info["timestamps_s"], tc[kept]) and abs(intr2.fps - 30.0) < 1.0
    assert "median" in out and "max" in out  # the offsets of the pairs are stated
    assert validates(obj, "cap_phone")


def test_numbered_frames_at_a_given_rate_and_a_world_frame_from_the_camera_file(tmp_path, source):
    """Redwood-style image/000001.jpg + depth/000001.png with --fps; a raw-format intrinsics.json as
    --intrinsics keeps its world_from_camera (and --depth-scale overrides its depth_scale)."""
    colors, depths, intr = source
    rec = tmp_path / "redwood"
    for kind, imgs in (("image", colors), ("depth", depths)):
        (rec / kind).mkdir(parents=True)
        for i, img in enumerate(imgs, 1):
            cv2.imwrite(str(rec / kind / f"{i:06d}.png"), img[..., ::-1] if img.ndim == 3 else img)
    cam = tmp_path / "intrinsics.json"
    cam.write_text(json.dumps({**intr.to_json(), "depth_scale": 4000.0}))  # world_from_camera: identity
    args = ("--intrinsics", cam, "--fps", 15, "--depth-scale", 1000)
    assert run("import", rec, tmp_path / "raw" / "thing" / "cap", *args) == 0
    c2, d2, intr2, info = imported(tmp_path / "raw" / "thing" / "cap")
    assert len(c2) == N and intr2.fps == 15.0 and intr2.depth_scale == 1000.0
    assert np.allclose(intr2.world_from_camera, np.eye(4)) and info["world_frame"].startswith(
        "world_from_camera"
    )
    assert np.allclose(info["timestamps_s"], np.arange(1, N + 1) / 15)


def test_pair_by_time_is_nearest_and_one_to_one():
    tc = np.array([0.0, 0.033, 0.066, 0.100])
    td = np.array([0.001, 0.029, 0.034, 0.070])
    # colour 1 takes the closer depth 2 (1 ms, not 4 ms); depth 1 and colour 3 have no partner left
    assert pair_by_time(tc, td, 0.02) == [(0, 0), (1, 2), (2, 3)]
    assert pair_by_time(tc, td, 0.002) == [(0, 0), (1, 2)]


class StandInMKV:
    """open3d's AzureKinectMKVReader's interface, over frames in memory (None: a capture missing an
    image); the metadata is a real AzureKinectMKVMetadata read from the JSON open3d writes."""

    frames: list = []
    metadata = None

    def open(self, path):
        self.left = list(StandInMKV.frames)
        return True

    def get_metadata(self):
        return o3d.io.read_azure_kinect_mkv_metadata(str(StandInMKV.metadata))

    def is_eof(self):
        return not self.left

    def next_frame(self):
        return self.left.pop(0)

    def close(self):
        pass


def test_azure_kinect_path_with_a_stand_in_reader(tmp_path, source, monkeypatch):
    colors, depths, intr = source
    frames = []
    for c, d in zip(colors, depths, strict=True):
        rgbd = o3d.geometry.RGBDImage()
        rgbd.color, rgbd.depth = o3d.geometry.Image(c), o3d.geometry.Image(d)
        frames.append(rgbd)
    frames.insert(0, None)  # the first capture without a depth image, as the device starts
    StandInMKV.frames = frames
    StandInMKV.metadata = tmp_path / "meta.json"
    StandInMKV.metadata.write_text(json.dumps({
        "color_mode": "MJPG_720P", "depth_mode": "NFOV_UNBINNED", "serial_number": "000000000000",
        "width": intr.width, "height": intr.height, "stream_length_usec": int(len(frames) / 30 * 1e6),
        "intrinsic_matrix": intr.to_json()["intrinsic_matrix"],
    }))  # fmt: skip
    monkeypatch.setattr(o3d.io, "AzureKinectMKVReader", StandInMKV)
    mkv = tmp_path / "take.mkv"
    mkv.write_bytes(b"\x1a\x45\xdf\xa3")
    summary = import_recording(mkv, tmp_path / "raw" / "thing" / "cap_k4a")
    c2, d2, intr2, info = imported(tmp_path / "raw" / "thing" / "cap_k4a")
    assert len(c2) == N and all((a == b).all() for a, b in zip(colors, c2, strict=True))
    assert all((a == b).all() for a, b in zip(depths, d2, strict=True)) and intr2.depth_scale == 1000.0
    assert same_camera(intr, intr2) and intr2.fps == 30.0 and info["timestamps_s"] is None
    assert summary["dropped"] == ["capture 0: no colour or no depth image"]


def test_azure_kinect_mkv_with_open3d_says_what_it_needs(tmp_path, capsys):
    """The real reader: where the Azure Kinect SDK is missing (as here) one line says so."""
    mkv = tmp_path / "take.mkv"
    mkv.write_bytes(b"\x1a\x45\xdf\xa3" + bytes(100))
    assert run("import", mkv, tmp_path / "raw" / "thing" / "cap") == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {mkv}: ") and "\n" not in err
    assert "Azure Kinect Sensor SDK" in err or "cannot open it" in err
    assert not (tmp_path / "raw" / "thing" / "cap").exists()


def test_import_all_imports_each_recording_once(tmp_path, source, capsys):
    colors, depths, intr = source
    obj = tmp_path / "raw" / "thing"
    write_realsense_bag(obj / "recordings" / "take_1.bag", colors, depths, intr.K)
    times = [5.0 + i / 15 for i in range(N)]
    folder = write_stamped_folder(obj / "recordings" / "take_2", colors, depths, times, times)
    o3d.io.write_pinhole_camera_intrinsic(
        str(folder / "intrinsics.json"),
        o3d.camera.PinholeCameraIntrinsic(intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy),
    )
    assert run("import-all", obj) == 0
    assert sorted(p.name for p in obj.iterdir()) == ["recordings", "take_1", "take_2"]
    assert frames_of(obj / "take_2")[2].intrinsics.fps == 15.0
    capsys.readouterr()
    assert run("import-all", obj) == 0
    assert "take_1: exists" in capsys.readouterr().out
    write_object_yaml(obj, test_captures=["take_2"])
    assert run("validate", obj) == 0  # recordings/ is no capture


def test_an_option_that_does_not_apply_is_an_error(tmp_path, source):
    colors, depths, intr = source
    bag = write_realsense_bag(tmp_path / "rec.bag", colors, depths, intr.K)
    with pytest.raises(CaptureError, match="--intrinsics, --time-unit does not apply to a .bag"):
        import_recording(bag, tmp_path / "raw" / "thing" / "cap", intrinsics="x.json", time_unit="ms")
