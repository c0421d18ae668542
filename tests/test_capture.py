"""Raw capture validation: every bad input gives a finding that names its file."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from builders import write_object_yaml

from hoic.capture import Capture, CaptureError, validate_object, write_png


def problems_for(obj):
    probs = validate_object(obj)
    assert probs, "expected the validator to find a problem"
    return probs


def assert_names(probs, path, words):
    hits = [p for p in probs if str(path) in p]
    assert hits, f"no finding names {path}: {probs}"
    assert any(all(w in p for w in words) for p in hits), f"{words} not in {hits}"


def test_valid_capture_has_no_problems(tiny_object):
    assert validate_object(tiny_object) == []
    cap = Capture.open(tiny_object / "cap_000")
    assert len(cap) == 3
    assert cap.color(0).shape == (48, 64, 3) and cap.depth(0).dtype == np.float32
    assert 0.4 <= cap.depth(1).min() and cap.depth(1).max() < 0.9


def test_missing_depth_frame(tiny_object):
    f = tiny_object / "cap_000" / "depth" / "000001.png"
    f.unlink()
    assert_names(problems_for(tiny_object), tiny_object / "cap_000" / "color" / "000001.png", ["without depth"])


def test_unpaired_extra_depth_frame(tiny_object):
    cap = tiny_object / "cap_000"
    write_png(cap / "depth" / "000003.png", np.full((48, 64), 500, np.uint16))
    assert_names(problems_for(tiny_object), cap / "depth" / "000003.png", ["without colour"])


def test_truncated_image(tiny_object):
    f = tiny_object / "cap_000" / "color" / "000002.png"
    f.write_bytes(f.read_bytes()[:200])
    assert_names(problems_for(tiny_object), f, ["truncated"])


def test_unreadable_image(tiny_object):
    f = tiny_object / "cap_000" / "depth" / "000000.png"
    f.write_bytes(b"this is not an image at all, just text padding the file out")
    assert_names(problems_for(tiny_object), f, [])


def test_colour_size_differs_from_intrinsics(tiny_object):
    f = tiny_object / "cap_000" / "color" / "000001.png"
    write_png(f, np.zeros((40, 60, 3), np.uint8))
    assert_names(problems_for(tiny_object), f, ["60x40", "64x48"])


def test_depth_size_differs_from_intrinsics(tiny_object):
    f = tiny_object / "cap_000" / "depth" / "000001.png"
    write_png(f, np.full((48, 32), 500, np.uint16))
    assert_names(problems_for(tiny_object), f, ["32x48"])


def test_depth_wrong_type(tiny_object):
    f = tiny_object / "cap_000" / "depth" / "000001.png"
    write_png(f, np.full((48, 64), 5, np.uint8))
    assert_names(problems_for(tiny_object), f, ["uint16"])


def test_broken_frame_numbering(tiny_object):
    cap = tiny_object / "cap_000"
    for kind in ("color", "depth"):
        (cap / kind / "000001.png").rename(cap / kind / "000007.png")
    assert_names(problems_for(tiny_object), cap, ["broken frame numbering", "000001"])


def test_badly_named_frame(tiny_object):
    f = tiny_object / "cap_000" / "color" / "frame1.png"
    f.write_bytes(b"")
    assert_names(problems_for(tiny_object), f, ["not a frame file"])


def test_all_zero_depth(tiny_object):
    f = tiny_object / "cap_000" / "depth" / "000002.png"
    write_png(f, np.zeros((48, 64), np.uint16))
    assert_names(problems_for(tiny_object), f, ["zero everywhere"])


def test_missing_intrinsics_field(tiny_object):
    f = tiny_object / "cap_000" / "intrinsics.json"
    d = json.loads(f.read_text())
    del d["fps"]
    f.write_text(json.dumps(d))
    assert_names(problems_for(tiny_object), f, ["fps"])


def test_intrinsics_unknown_key_and_bad_type(tiny_object):
    f = tiny_object / "cap_000" / "intrinsics.json"
    d = json.loads(f.read_text())
    d["widht"] = 64
    d["height"] = "48"
    f.write_text(json.dumps(d))
    probs = problems_for(tiny_object)
    assert_names(probs, f, ["unknown key", "widht"])
    assert_names(probs, f, ["height", "positive integer"])


def test_object_yaml_missing(tiny_object):
    (tiny_object / "object.yaml").unlink()
    assert_names(problems_for(tiny_object), tiny_object / "object.yaml", ["missing"])


def test_object_yaml_missing_mass_and_density(tiny_object):
    write_object_yaml(tiny_object, mass=None)
    f = tiny_object / "object.yaml"
    text = f.read_text().replace("mass: null\n", "")
    f.write_text(text)
    assert_names(problems_for(tiny_object), f, ["mass", "density"])


@pytest.mark.parametrize(
    "override,words",
    [
        ({"mass": "heavy"}, ["'mass'", "positive number"]),
        ({"mass": -1}, ["'mass'", "positive"]),
        ({"color_hints": {"object_rgb": [300, 0, 0]}}, ["object_rgb"]),
        ({"color_hints": "red"}, ["color_hints"]),
        ({"depth_range": [1.0, 0.5]}, ["depth_range"]),
        ({"test_captures": "cap_000"}, ["test_captures"]),
        ({"name": 3}, ["'name'"]),
    ],
)
def test_object_yaml_ill_typed(tiny_object, override, words):
    write_object_yaml(tiny_object, **override)
    assert_names(problems_for(tiny_object), tiny_object / "object.yaml", words)


def test_object_yaml_unknown_key(tiny_object):
    write_object_yaml(tiny_object, colour="red")
    assert_names(problems_for(tiny_object), tiny_object / "object.yaml", ["unknown key", "colour"])


def test_object_yaml_missing_test_capture_and_mesh(tiny_object):
    write_object_yaml(tiny_object, test_captures=["nope"], mesh="scan.obj")
    probs = problems_for(tiny_object)
    assert_names(probs, tiny_object / "object.yaml", ["nope"])
    assert_names(probs, tiny_object / "object.yaml", ["scan.obj"])


def test_empty_object_folder(tmp_path):
    obj = tmp_path / "empty"
    write_object_yaml(obj, test_captures=[])
    assert_names(problems_for(obj), obj, ["no captures"])


def test_capture_open_raises_naming_file(tiny_object):
    f = tiny_object / "cap_000" / "color" / "000001.png"
    write_png(f, np.zeros((40, 60, 3), np.uint8))
    cap = Capture.open(tiny_object / "cap_000")
    with pytest.raises(CaptureError, match="000001.png"):
        cap.color(1)


def test_cli_validate_exit_codes(tiny_object):
    ok = subprocess.run([sys.executable, "-m", "hoic.cli", "validate", str(tiny_object)], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    (tiny_object / "cap_000" / "depth" / "000001.png").unlink()
    bad = subprocess.run([sys.executable, "-m", "hoic.cli", "validate", str(tiny_object)], capture_output=True, text=True)
    assert bad.returncode == 1 and "000001.png" in bad.stdout
