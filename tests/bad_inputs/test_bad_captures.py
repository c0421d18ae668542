"""Bad captures and object.yaml files (issue 15, cases 2, 3, 6b, 7 and the mesh path of 4): each gives
exactly one problem that names the file and what is wrong (and the key), through ``validate_object``
and the ``hoic validate`` command, and nothing is written."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from builders import write_object_yaml

from hoic.capture import Capture, CaptureError, check_object_yaml, validate_capture, validate_object

ROOT = Path(__file__).resolve().parents[2]


def _tree(root: Path) -> dict[str, tuple[int, int]]:
    return {str(f.relative_to(root)): (f.stat().st_size, f.stat().st_mtime_ns) for f in root.rglob("*")}


def one_problem(obj: Path, path: Path, words: list[str]) -> str:
    """validate_object finds exactly one problem, naming ``path`` with every word; nothing written."""
    before = _tree(obj.parent)
    probs = validate_object(obj)
    assert _tree(obj.parent) == before, "validation wrote or changed a file"
    assert len(probs) == 1, f"expected one problem, got {probs}"
    assert probs[0].startswith(f"{path}: "), probs[0]
    for w in words:
        assert w in probs[0], f"{w!r} not in {probs[0]!r}"
    return probs[0]


def hoic_validate(obj: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hoic.cli", "validate", str(obj)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


# ------------------------------------------------------------------------ case 2: intrinsic matrix
# column-major (Open3D): [fx, 0, 0, 0, fy, 0, cx, cy, 1]; the tiny capture is 64x48 with fx = fy = 60
MATRICES = {
    "row_major": (
        [60, 0, 31.5, 0, 60, 23.5, 0, 0, 1],
        ["looks row-major", "column-major as open3d writes it"],
    ),
    "bottom_row": ([60, 0, 0.5, 0, 60, 0, 31.5, 23.5, 1], ["bottom row must be 0 0 1", "0.5 0 1"]),
    "last_entry": ([60, 0, 0, 0, 60, 0, 31.5, 23.5, 2], ["bottom row must be 0 0 1", "0 0 2"]),
    "skew": ([60, 0, 0, 1.5, 60, 0, 31.5, 23.5, 1], ["skew", "must be 0", "1.5"]),
    "lower_triangle": ([60, 0.7, 0, 0, 60, 0, 31.5, 23.5, 1], ["skew", "0.7"]),
    "negative_focal": ([60, 0, 0, 0, -60, 0, 31.5, 23.5, 1], ["focal lengths must be positive", "fy = -60"]),
    "zero_focal": ([0, 0, 0, 0, 60, 0, 31.5, 23.5, 1], ["focal lengths must be positive", "fx = 0"]),
    "principal_point_outside": (
        [60, 0, 0, 0, 60, 0, 64, 23.5, 1],
        ["principal point (64, 23.5)", "outside the 64x48"],
    ),
    "principal_point_negative": ([60, 0, 0, 0, 60, 0, 31.5, -3, 1], ["principal point", "outside"]),
}


@pytest.mark.parametrize("case", sorted(MATRICES))
def test_bad_intrinsic_matrix(tiny_object, case):
    km, words = MATRICES[case]
    f = tiny_object / "cap_000" / "intrinsics.json"
    f.write_text(json.dumps({**json.loads(f.read_text()), "intrinsic_matrix": km}))
    one_problem(tiny_object, f, ["'intrinsic_matrix'", *words])
    with pytest.raises(CaptureError, match="intrinsic_matrix"):
        Capture.open(tiny_object / "cap_000")


def test_column_major_matrix_reads_its_principal_point(tiny_object):
    f = tiny_object / "cap_000" / "intrinsics.json"
    f.write_text(
        json.dumps({**json.loads(f.read_text()), "intrinsic_matrix": [60, 0, 0, 0, 61, 0, 30.0, 20.0, 1]})
    )
    assert validate_object(tiny_object) == []
    intr = Capture.open(tiny_object / "cap_000").intrinsics
    assert (intr.fx, intr.fy, intr.cx, intr.cy) == (60, 61, 30.0, 20.0)


# ------------------------------------------------------------------------------ case 3: images
def _jpeg(h: int = 48, w: int = 64, seed: int = 0) -> bytes:
    """A textured colour frame as JPEG (a gradient with noise, like a camera image)."""
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([x * 255 // w, y * 255 // h, (x + y) % 256], -1)
    img = np.clip(img + np.random.default_rng(seed).integers(0, 40, img.shape), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert ok
    return buf.tobytes()


def _with_jpeg_colour(obj: Path) -> Path:
    """The capture's colour frames as .jpg files; returns the capture."""
    cap = obj / "cap_000"
    for i, f in enumerate(sorted((cap / "color").glob("*.png"))):
        f.unlink()
        (cap / "color" / f"{i:06d}.jpg").write_bytes(_jpeg(seed=i))
    assert validate_object(obj) == []
    return cap


def _overwrite_middle(data: bytes, start: int, end: int, seed: int, n: int = 200) -> bytes:
    mid = (start + end - n) // 2
    out = bytearray(data)
    out[mid : mid + n] = np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()
    return bytes(out)


def _entropy_span(jpeg: bytes) -> tuple[int, int]:
    """Where the entropy-coded scan data of a baseline JPEG lies: after the SOS header, before EOI."""
    sos = jpeg.index(b"\xff\xda")
    return sos + 2 + int.from_bytes(jpeg[sos + 2 : sos + 4], "big"), len(jpeg) - 2


def _jpeg_cut_in_half(f: Path, seed: int = 0) -> Path:
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2] + b"\xff\xd9")  # end marker put back: not "truncated"
    return f


def _jpeg_random_middle(f: Path, seed: int = 0) -> Path:
    data = f.read_bytes()
    f.write_bytes(_overwrite_middle(data, *_entropy_span(data), seed))
    return f


def _png_random_middle(f: Path, seed: int = 0) -> Path:
    data = f.read_bytes()
    f.write_bytes(_overwrite_middle(data, 60, len(data) - 12, seed))  # inside IDAT: its CRC no longer matches
    return f


def _png_cut_iend_kept(f: Path, seed: int = 0) -> Path:
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2] + data[-12:])  # half the IDAT, then the IEND chunk
    return f


def _png_colour_random_middle(cap: Path) -> Path:
    """A png colour frame among the jpgs, damaged."""
    from hoic.capture import write_png

    (cap / "color" / "000001.jpg").unlink()
    write_png(
        cap / "color" / "000001.png", np.random.default_rng(5).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    )
    return _png_random_middle(cap / "color" / "000001.png")


JPEG_WORDS = ["corrupt image data", "libjpeg: Corrupt JPEG data"]
PNG_WORDS = ["unreadable image", "libpng error"]
IMAGES = {  # case -> (damage(capture) -> damaged file, words)
    "jpeg_cut_in_half_end_marker_appended": (lambda c: _jpeg_cut_in_half(c / "color/000001.jpg"), JPEG_WORDS),
    **{
        f"jpeg_200_random_bytes_seed{s}": (
            lambda c, s=s: _jpeg_random_middle(c / f"color/00000{s % 3}.jpg", s),
            JPEG_WORDS,
        )
        for s in range(4)
    },
    "png_colour_200_random_bytes": (_png_colour_random_middle, PNG_WORDS),
    "png_depth_200_random_bytes": (lambda c: _png_random_middle(c / "depth/000002.png"), PNG_WORDS),
    "png_depth_cut_iend_kept": (
        lambda c: _png_cut_iend_kept(c / "depth/000000.png"),
        ["unreadable image", "PNG chunk IDAT", "runs past the end of the file: truncated"],
    ),
}


@pytest.mark.parametrize("case", sorted(IMAGES))
def test_damaged_image_is_one_problem_naming_it(tiny_object, case, capfd):
    cap = _with_jpeg_colour(tiny_object)
    damage, words = IMAGES[case]
    capfd.readouterr()
    f = damage(cap)
    one_problem(tiny_object, f, words)
    err = capfd.readouterr().err
    assert "Corrupt JPEG" not in err and "libpng" not in err, f"decoder message leaked to stderr: {err!r}"
    c = Capture.open(cap)
    with pytest.raises(CaptureError, match=str(f)):  # what the tracker reads
        (c.color if f.parent.name == "color" else c.depth)(int(f.stem))


def test_damaged_label_mask_names_it(tiny_object):
    from hoic.capture import write_png

    m = tiny_object / "cap_000" / "labels" / "mask" / "000001.png"
    write_png(m, (np.random.default_rng(0).random((48, 64)) > 0.5).astype(np.uint8) * 255)
    assert validate_object(tiny_object) == []
    _png_random_middle(m)
    one_problem(tiny_object, m, ["unreadable image", "libpng"])


def test_tracking_stops_at_a_damaged_frame_without_output(tiny_object, tmp_path):
    """track_capture reads frame 0 first: the cut JPEG stops it with the validator's message, no files."""
    from hoic import config
    from hoic.capture import load_object_yaml
    from hoic.tracking.track import track_capture

    cap = _with_jpeg_colour(tiny_object)
    _jpeg_cut_in_half(cap / "color" / "000000.jpg")
    cfg = config.load(ROOT / "config.yaml")["tracking"]
    out = tmp_path / "work"
    with pytest.raises(CaptureError, match=r"000000\.jpg: corrupt image data"):
        track_capture(cap, load_object_yaml(tiny_object), out / "track.npz", out / "fusion.npz", **cfg)
    assert not out.exists() or not any(out.iterdir())


def test_stderr_is_restored_after_decoding(tiny_object, capfd):
    """The decoder's stderr is only borrowed: other output still reaches the real stderr."""
    cap = _with_jpeg_colour(tiny_object)
    capfd.readouterr()
    assert validate_capture(cap) == []
    os.write(2, b"after decoding\n")
    assert "after decoding" in capfd.readouterr().err


# ------------------------------------------------------------------- cases 6b, 7: object.yaml
YAML_OK = "name: thing\ncolor_hints:\n  object_rgb: [200, 50, 40]\ntest_captures: [cap_000]\n"
OBJECT_YAMLS = {  # case -> (object.yaml bytes, words)
    "latin1_bytes": (
        (YAML_OK + "# Gewürzdose aus Blech\nmass: 0.02\n").encode("latin-1"),
        ["not UTF-8", "byte 0xfc on line 5"],
    ),
    "mass_1e30": ((YAML_OK + "mass: 1e30\n").encode(), ["'mass'", "1e+30", "more than 100"]),
    "mass_minus_1e-3": ((YAML_OK + "mass: -1e-3\n").encode(), ["'mass'", "finite positive number", "-0.001"]),
    "mass_inf": ((YAML_OK + "mass: .inf\n").encode(), ["'mass'", "finite positive number", "inf"]),
    "density_nan": ((YAML_OK + "density: .NaN\n").encode(), ["'density'", "finite positive number", "nan"]),
    "density_2e5": (
        (YAML_OK + "density: 2e5\n").encode(),
        ["'density'", "200000", "denser than any material"],
    ),
    "mesh_dotdot_etc_passwd": (
        (YAML_OK + "mass: 0.02\nmesh: ../../../../etc/passwd\n").encode(),
        ["'mesh'", "../../../../etc/passwd", "outside the object folder"],
    ),
    "mesh_absolute_etc_passwd": (
        (YAML_OK + "mass: 0.02\nmesh: /etc/passwd\n").encode(),
        ["'mesh'", "/etc/passwd", "absolute path"],
    ),
    "mesh_dotdot_inside_path": (
        (YAML_OK + "mass: 0.02\nmesh: cap_000/../../other/mesh.obj\n").encode(),
        ["'mesh'", "outside the object folder"],
    ),
}


@pytest.mark.parametrize("case", sorted(OBJECT_YAMLS))
def test_bad_object_yaml(tiny_object, case):
    text, words = OBJECT_YAMLS[case]
    f = tiny_object / "object.yaml"
    f.write_bytes(text)
    one_problem(tiny_object, f, words)


def test_mesh_symlink_out_of_the_object_folder(tiny_object, tmp_path):
    import trimesh

    outside = tmp_path / "elsewhere.obj"
    trimesh.creation.box((0.04, 0.05, 0.06)).export(outside)
    (tiny_object / "mesh.obj").symlink_to(outside)
    write_object_yaml(tiny_object, mesh="mesh.obj")
    one_problem(
        tiny_object, tiny_object / "object.yaml", ["'mesh'", "outside the object folder", str(outside)]
    )


@pytest.mark.parametrize("text,value", [("1e-3", 1e-3), ("2.5e-2", 0.025), ("1E-2", 0.01), ("+5e-3", 0.005)])
def test_exponent_without_dot_is_a_number(tiny_object, text, value):
    """YAML 1.1 (PyYAML) reads 1e-3 as a string; object.yaml reads it as the number it is."""
    f = tiny_object / "object.yaml"
    f.write_text(YAML_OK + f"mass: {text}\ndepth_range: [1e-1, 2e0]\n")
    assert validate_object(tiny_object) == []
    data, _ = check_object_yaml(f)
    assert data["mass"] == pytest.approx(value) and isinstance(data["mass"], float)
    assert data["depth_range"] == [0.1, 2.0]


# ------------------------------------------------------------------------ the command line
CLI_CASES = {
    "row_major_intrinsics": ("cap_000/intrinsics.json", "looks row-major"),
    "jpeg_cut_in_half": ("cap_000/color/000001.jpg", "corrupt image data"),
    "latin1_object_yaml": ("object.yaml", "not UTF-8"),
    "mesh_etc_passwd": ("object.yaml", "outside the object folder"),
}


@pytest.mark.parametrize("case", sorted(CLI_CASES))
def test_hoic_validate_reports_one_line(tiny_object, case):
    name, words = CLI_CASES[case]
    if case == "row_major_intrinsics":
        f = tiny_object / name
        f.write_text(json.dumps({**json.loads(f.read_text()), "intrinsic_matrix": MATRICES["row_major"][0]}))
    elif case == "jpeg_cut_in_half":
        _jpeg_cut_in_half(_with_jpeg_colour(tiny_object) / "color" / "000001.jpg")
    elif case == "latin1_object_yaml":
        (tiny_object / name).write_bytes(OBJECT_YAMLS["latin1_bytes"][0])
    else:
        (tiny_object / name).write_bytes(OBJECT_YAMLS["mesh_dotdot_etc_passwd"][0])
    before = _tree(tiny_object.parent)
    r = hoic_validate(tiny_object)
    assert r.returncode == 1, r.stdout + r.stderr
    assert r.stdout.splitlines() == [r.stdout.strip()] and r.stdout.startswith(f"{tiny_object / name}: ")
    assert words in r.stdout
    assert "Traceback" not in r.stderr and "Corrupt JPEG" not in r.stderr, r.stderr
    assert _tree(tiny_object.parent) == before
