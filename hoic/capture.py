"""Raw capture format: reading, writing and validation (docs/capture.md).

    raw/<object>/object.yaml
    raw/<object>/<capture>/intrinsics.json      Open3D PinholeCameraIntrinsic + depth_scale + fps
    raw/<object>/<capture>/color/000000.png     8-bit colour (png or jpg), one file per frame
    raw/<object>/<capture>/depth/000000.png     uint16 depth, metres = value / depth_scale, 0 = no depth
    raw/<object>/<capture>/labels/              optional: labels.npz, mask/000000.png, synth.json

Every problem is reported with the file it is in; ``validate_object`` collects all of them
instead of stopping at the first, and ``CaptureError`` carries them for the command line.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
import threading
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from hoic import atomic

FRAME_RE = re.compile(r"^(\d{6})\.(png|jpg|jpeg)$")
NUM_FINGERTIPS = 5


class CaptureError(ValueError):
    """Bad input. ``problems`` lists every finding as 'path: what is wrong'."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


# ----------------------------------------------------------------------------------- object.yaml
OBJECT_KEYS: dict[str, str] = {
    "name": "object name (same as its folder)",
    "mass": "kg, 0 < mass <= 100 (give mass or density)",
    "density": "kg/m^3, 0 < density <= 25000 (give mass or density)",
    "color_hints": "mapping: object_rgb [r, g, b] (required), hand_rgb [r, g, b] (optional), 0-255",
    "depth_range": "[near, far] in metres: depth outside is background (optional)",
    "mesh": "path of a mesh of the object, metres, relative to the object folder and inside it (optional)",
    "test_captures": "list of capture folder names held out for testing",
}
COLOR_HINT_KEYS = ("object_rgb", "hand_rgb")
DEFAULT_HAND_RGB = (205, 155, 125)
DEFAULT_DEPTH_RANGE = (0.15, 1.5)


def _is_num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)


def _rgb_ok(v: Any) -> bool:
    return isinstance(v, list) and len(v) == 3 and all(_is_num(c) and 0 <= c <= 255 for c in v)


class _YamlLoader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e30``, ``1e-3`` and ``2.5e3`` as floats. PyYAML follows YAML 1.1,
    whose floats need a dot and a signed exponent, so ``mass: 1e-3`` would be the string '1e-3';
    YAML 1.2 reads it as a number."""


_YamlLoader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+.0123456789"),
)

# Physical bounds of object.yaml's numbers (a finite, positive value outside them is a typo or a unit slip).
MAX_MASS_KG = 100.0  # a hand-held object
MAX_DENSITY = 25_000.0  # kg/m^3: denser than any material (osmium: 22 590)


def check_object_yaml(path: Path) -> tuple[dict | None, list[str]]:
    """Parse and check object.yaml; returns (data with defaults filled, problems)."""
    p = str(path)
    if not path.is_file():
        return None, [f"{p}: missing (every raw/<object>/ needs an object.yaml)"]
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        return None, [f"{p}: not UTF-8 text (byte 0x{raw[e.start]:02x} on line {line}); save it as UTF-8"]
    try:
        data = yaml.load(text, Loader=_YamlLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as e:
        return None, [f"{p}: not valid YAML ({str(e).splitlines()[0]})"]
    if not isinstance(data, dict):
        return None, [f"{p}: must be a mapping of keys, got {type(data).__name__}"]
    probs = [
        f"{p}: unknown key {k!r} (known: {', '.join(OBJECT_KEYS)})" for k in data if k not in OBJECT_KEYS
    ]
    if not isinstance(data.get("name"), str) or not data.get("name"):
        probs.append(f"{p}: 'name' must be a non-empty string")
    has_m, has_d = "mass" in data, "density" in data
    if has_m == has_d:
        probs.append(f"{p}: give exactly one of 'mass' (kg) or 'density' (kg/m^3)")
    for k, top, unit in (
        ("mass", MAX_MASS_KG, "kg, a hand-held object"),
        ("density", MAX_DENSITY, "kg/m^3, denser than any material"),
    ):
        if k not in data:
            continue
        if not (_is_num(data[k]) and data[k] > 0):
            probs.append(f"{p}: '{k}' must be a finite positive number, got {data[k]!r}")
        elif data[k] > top:
            probs.append(f"{p}: '{k}' is {data[k]:g}: more than {top:g} ({unit}); check value and unit")
    hints = data.get("color_hints")
    if not isinstance(hints, dict):
        probs.append(f"{p}: 'color_hints' must be a mapping with object_rgb: [r, g, b]")
    else:
        for k in hints:
            if k not in COLOR_HINT_KEYS:
                probs.append(f"{p}: unknown key 'color_hints.{k}' (known: {', '.join(COLOR_HINT_KEYS)})")
        if not _rgb_ok(hints.get("object_rgb")):
            probs.append(f"{p}: 'color_hints.object_rgb' must be [r, g, b] with values 0-255")
        if "hand_rgb" in hints and not _rgb_ok(hints["hand_rgb"]):
            probs.append(f"{p}: 'color_hints.hand_rgb' must be [r, g, b] with values 0-255")
    dr = data.get("depth_range", list(DEFAULT_DEPTH_RANGE))
    if not (isinstance(dr, list) and len(dr) == 2 and all(_is_num(x) for x in dr) and 0 <= dr[0] < dr[1]):
        probs.append(f"{p}: 'depth_range' must be [near, far] metres with 0 <= near < far, got {dr!r}")
    if "mesh" in data:
        probs += _check_mesh_path(path, data["mesh"])
    tc = data.get("test_captures", [])
    if not (isinstance(tc, list) and all(isinstance(c, str) for c in tc)):
        probs.append(f"{p}: 'test_captures' must be a list of capture names")
    if probs:
        return None, probs
    out = dict(data)
    out["color_hints"] = {"hand_rgb": list(DEFAULT_HAND_RGB), **hints}
    out["depth_range"] = list(dr)
    out["test_captures"] = list(tc)
    return out, []


def _check_mesh_path(yaml_path: Path, mesh: Any) -> list[str]:
    """object.yaml's ``mesh`` must name a file inside the object folder (symbolic links resolved)."""
    p = str(yaml_path)
    if not isinstance(mesh, str) or not mesh.strip():
        return [f"{p}: 'mesh' must be a file path string, got {mesh!r}"]
    if os.path.isabs(mesh):
        return [f"{p}: 'mesh' {mesh!r} is an absolute path: give it relative to the object folder"]
    folder = yaml_path.parent.resolve()
    target = (folder / mesh).resolve()
    if not target.is_relative_to(folder):
        return [f"{p}: 'mesh' {mesh!r} points outside the object folder {yaml_path.parent} (to {target})"]
    return []


def load_object_yaml(obj_dir: str | os.PathLike) -> dict:
    data, probs = check_object_yaml(Path(obj_dir) / "object.yaml")
    if probs:
        raise CaptureError(probs)
    return data


# ------------------------------------------------------------------------------- intrinsics.json
INTRINSICS_KEYS = {
    "width": "image width, pixels",
    "height": "image height, pixels",
    "intrinsic_matrix": "3x3 camera matrix, 9 numbers, column-major (Open3D's layout)",
    "depth_scale": "depth png value per metre (1000 = millimetres)",
    "fps": "frames per second",
    "world_from_camera": "optional 4x4 row-major transform; world z is up (against gravity)",
}


@dataclass
class Intrinsics:
    """Pinhole camera of one capture. ``world_from_camera`` (4, 4) or None when unknown."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale: float = 1000.0
    fps: float = 30.0
    world_from_camera: np.ndarray | None = None

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def scaled(self, factor: float) -> Intrinsics:
        """Intrinsics for an image resized by ``factor`` (e.g. 0.5 for 640x480 -> 320x240)."""
        return Intrinsics(
            int(round(self.width * factor)),
            int(round(self.height * factor)),
            self.fx * factor,
            self.fy * factor,
            (self.cx + 0.5) * factor - 0.5,
            (self.cy + 0.5) * factor - 0.5,
            self.depth_scale,
            self.fps,
            self.world_from_camera,
        )

    def to_json(self) -> dict:
        d = {
            "width": self.width,
            "height": self.height,
            "intrinsic_matrix": [self.fx, 0.0, 0.0, 0.0, self.fy, 0.0, self.cx, self.cy, 1.0],
            "depth_scale": self.depth_scale,
            "fps": self.fps,
        }
        if self.world_from_camera is not None:
            d["world_from_camera"] = np.asarray(self.world_from_camera).tolist()
        return d


def check_intrinsics(path: Path) -> tuple[Intrinsics | None, list[str]]:
    p = str(path)
    if not path.is_file():
        return None, [f"{p}: missing"]
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        return None, [f"{p}: not valid JSON ({e})"]
    if not isinstance(d, dict):
        return None, [f"{p}: must be a JSON object"]
    probs = [
        f"{p}: unknown key {k!r} (known: {', '.join(INTRINSICS_KEYS)})" for k in d if k not in INTRINSICS_KEYS
    ]
    posint = lambda x: isinstance(x, int) and not isinstance(x, bool) and x > 0  # noqa: E731
    for k in ("width", "height"):
        if not posint(d.get(k)):
            probs.append(f"{p}: '{k}' must be a positive integer, got {d.get(k)!r}")
    size = (d["width"], d["height"]) if posint(d.get("width")) and posint(d.get("height")) else None
    km = d.get("intrinsic_matrix")
    if not (isinstance(km, list) and len(km) == 9 and all(_is_num(x) for x in km)):
        probs.append(f"{p}: 'intrinsic_matrix' must be 9 numbers (column-major 3x3)")
        km = None
    elif (bad := _check_camera_matrix(km, size)) is not None:
        probs.append(f"{p}: 'intrinsic_matrix' {bad}")
    for k in ("depth_scale", "fps"):
        if not (_is_num(d.get(k)) and d[k] > 0):
            probs.append(f"{p}: '{k}' must be a positive number, got {d.get(k)!r}")
    wfc = d.get("world_from_camera")
    if wfc is not None:
        a = np.asarray(wfc, dtype=object)
        ok = a.shape == (4, 4) and all(_is_num(x) for x in a.ravel())
        if ok:
            a = a.astype(float)
            R = a[:3, :3]
            ok = np.allclose(R @ R.T, np.eye(3), atol=1e-4) and np.allclose(a[3], [0, 0, 0, 1])
        if not ok:
            probs.append(f"{p}: 'world_from_camera' must be a 4x4 rigid transform (rotation + translation)")
    if probs:
        return None, probs
    return Intrinsics(
        d["width"],
        d["height"],
        float(km[0]),
        float(km[4]),
        float(km[6]),
        float(km[7]),
        float(d["depth_scale"]),
        float(d["fps"]),
        None if wfc is None else np.asarray(wfc, float),
    ), []


def _check_camera_matrix(km: list, size: tuple[int, int] | None) -> str | None:
    """What is wrong with a pinhole camera matrix stored column-major (Open3D's layout: the list is
    [fx, 0, 0,  0, fy, 0,  cx, cy, 1], columns one after the other), or None. ``size`` (width,
    height) bounds the principal point when known."""
    fx, fy, cx, cy = km[0], km[4], km[6], km[7]
    tol = 1e-6 * max(abs(fx), abs(fy), 1.0)
    zero = lambda *i: all(abs(km[j]) <= tol for j in i)  # noqa: E731
    if zero(1, 3, 6, 7) and not zero(2, 5) and km[8] == 1:
        # cx, cy sit where the bottom row belongs: the matrix was written row by row
        return (
            f"looks row-major ({_fmt(km)}: cx, cy at positions 3 and 6); the format is column-major "
            f"as open3d writes it: [fx, 0, 0, 0, fy, 0, cx, cy, 1]"
        )
    if not (zero(2, 5) and km[8] == 1):
        return (
            f"bottom row must be 0 0 1 (entries 3, 6, 9 of the column-major list), got "
            f"{km[2]:g} {km[5]:g} {km[8]:g} in {_fmt(km)}"
        )
    if not zero(1, 3):
        return f"skew entries (2 and 4 of the column-major list) must be 0, got {km[1]:g} and {km[3]:g}"
    if not (fx > 0 and fy > 0):
        return f"focal lengths must be positive, got fx = {fx:g}, fy = {fy:g}"
    if size is not None and not (0 <= cx < size[0] and 0 <= cy < size[1]):
        return f"principal point ({cx:g}, {cy:g}) lies outside the {size[0]}x{size[1]} image"
    return None


def _fmt(km: list) -> str:
    return "[" + ", ".join(f"{x:g}" for x in km) + "]"


def read_intrinsics(path: str | os.PathLike) -> Intrinsics:
    intr, probs = check_intrinsics(Path(path))
    if probs:
        raise CaptureError(probs)
    return intr


# ---------------------------------------------------------------------------------------- images
def _truncated(data: bytes) -> bool:
    """True when a PNG lacks its IEND chunk or a JPEG its end-of-image marker (a cut-off file
    that OpenCV may still half-decode without complaint)."""
    tail = data[-12:]
    if data.startswith(b"\x89PNG"):
        return b"IEND" not in tail
    if data.startswith(b"\xff\xd8"):
        return not tail.rstrip(b"\x00").endswith(b"\xff\xd9")
    return False


# libjpeg and libpng report damage they decode around (a JPEG cut short with its end marker put
# back, bytes overwritten in the entropy-coded data, a bad PNG CRC) only as a warning printed on the
# C-level stderr: OpenCV returns a half-grey image without a sign, Pillow flags only some of these
# and never a cut-short JPEG. So each decode runs with file descriptor 2 sent to a temporary file
# (about 0.1 ms on a 2 ms 640x480 decode), and a decoder message there makes the image bad. Lines
# that are no decoder message (another thread's output in the same instant) are passed on to
# stderr, and so is libpng's warning about colour-profile chunks, which leaves the pixels intact.
_DECODER_MESSAGE = re.compile(
    r"Corrupt JPEG data|Premature end of JPEG|Invalid SOS parameters|Inconsistent progression|"
    r"Huffman|JPEG datastream|libpng (error|warning)"
)
_HARMLESS = re.compile(r"libpng warning: (iCCP|sRGB|cHRM|gAMA)")
_DECODE_LOCK = threading.Lock()  # one redirected decode at a time: messages land in their own file


def _decode(data: bytes) -> tuple[np.ndarray | None, list[str]]:
    """cv2.imdecode (IMREAD_UNCHANGED) of an encoded image; returns (image or None, the decoder's
    complaints)."""
    buf = np.frombuffer(data, np.uint8)
    with _DECODE_LOCK, tempfile.TemporaryFile() as log:
        try:
            saved = os.dup(2)
        except OSError:  # no stderr at all: nothing can be captured
            return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED), []
        try:
            os.dup2(log.fileno(), 2)
            img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        log.seek(0)
        lines = log.read().decode("utf-8", "replace").splitlines()
    complaints = [x.strip() for x in lines if _DECODER_MESSAGE.search(x) and not _HARMLESS.search(x)]
    others = [x for x in lines if x.strip() not in complaints]
    if others:
        os.write(2, ("\n".join(others) + "\n").encode())
    return img, [x if x.startswith("libpng") else f"libjpeg: {x}" for x in complaints]


def _png_damage(data: bytes) -> str | None:
    """Where a PNG's chunk structure is broken (length past the end, CRC mismatch, no IEND), or None:
    explains a png that OpenCV rejects without a decoder message."""
    pos = 8
    while pos + 12 <= len(data):
        n, kind = int.from_bytes(data[pos : pos + 4], "big"), data[pos + 4 : pos + 8].decode("latin-1")
        end = pos + 12 + n
        if end > len(data):
            return f"PNG chunk {kind} at byte {pos} runs past the end of the file: truncated"
        if zlib.crc32(data[pos + 4 : end - 4]) != int.from_bytes(data[end - 4 : end], "big"):
            return f"PNG chunk {kind} at byte {pos}: CRC mismatch"
        if kind == "IEND":
            return None
        pos = end
    return "PNG without an IEND chunk: truncated"


def _load_image(path: Path) -> np.ndarray:
    """Decode one image file in full (IMREAD_UNCHANGED); CaptureError naming the file if it is
    missing, empty, cut off, undecodable or decoded with a warning of damage."""
    if not path.is_file():
        raise CaptureError([f"{path}: missing"])
    data = path.read_bytes()
    if not data or _truncated(data):
        raise CaptureError([f"{path}: truncated or empty image file"])
    img, complaints = _decode(data)
    if img is None and not complaints and data.startswith(b"\x89PNG") and (why := _png_damage(data)):
        complaints = [why]
    if complaints:
        what = "corrupt image data" if img is not None else "unreadable image"
        raise CaptureError([f"{path}: {what} ({'; '.join(complaints)})"])
    if img is None:
        raise CaptureError([f"{path}: unreadable image"])
    return img


def read_image(path: Path, depth: bool) -> np.ndarray:
    """Read one frame; raises CaptureError naming the file if it is unreadable, damaged or
    ill-typed. Colour comes back RGB uint8 (H, W, 3); depth as the raw uint16 (H, W)."""
    img = _load_image(path)
    if depth:
        if img.dtype != np.uint16 or img.ndim != 2:
            raise CaptureError(
                [f"{path}: depth must be single-channel uint16, got {img.dtype} with shape {img.shape}"]
            )
        return img
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] not in (3, 4):
        raise CaptureError([f"{path}: colour must be 8-bit RGB, got {img.dtype} with shape {img.shape}"])
    return cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2RGB)


def frame_files(folder: Path) -> tuple[dict[int, Path], list[str]]:
    """Frame number -> file for color/ or depth/, plus problems with names."""
    probs, frames = [], {}
    for f in sorted(folder.iterdir()):
        m = FRAME_RE.match(f.name)
        if not m:
            probs.append(f"{f}: not a frame file (expected NNNNNN.png or .jpg)")
            continue
        n = int(m.group(1))
        if n in frames:
            probs.append(f"{f}: frame {n} appears twice ({frames[n].name})")
        frames[n] = f
    return frames, probs


# -------------------------------------------------------------------------------------- captures
def list_captures(obj_dir: str | os.PathLike) -> list[str]:
    """Capture folders of an object: sub-folders holding a color/ folder or intrinsics.json."""
    obj = Path(obj_dir)
    if not obj.is_dir():
        return []
    return sorted(
        c.name
        for c in obj.iterdir()
        if c.is_dir()
        and not c.name.startswith(".")
        and ((c / "color").is_dir() or (c / "intrinsics.json").exists())
    )


@dataclass
class Capture:
    """One RGBD capture on disk. Frames are numbered 0..n-1 (``validate_capture`` checks that)."""

    path: Path
    intrinsics: Intrinsics
    color_files: list[Path]
    depth_files: list[Path]
    _labels: dict | None = field(default=None, repr=False)

    @classmethod
    def open(cls, path: str | os.PathLike) -> Capture:
        path = Path(path)
        intr = read_intrinsics(path / "intrinsics.json")
        probs = []
        c, pc = (
            frame_files(path / "color") if (path / "color").is_dir() else ({}, [f"{path / 'color'}: missing"])
        )
        d, pd = (
            frame_files(path / "depth") if (path / "depth").is_dir() else ({}, [f"{path / 'depth'}: missing"])
        )
        probs += pc + pd
        n = len(c)
        if n == 0 and not probs:
            probs.append(f"{path / 'color'}: no frames")
        if sorted(c) != list(range(n)) or sorted(d) != sorted(c):
            probs.append(
                f"{path}: frames must be numbered 000000.. without gaps, with one depth per colour frame"
            )
        if probs:
            raise CaptureError(probs)
        return cls(path, intr, [c[i] for i in range(n)], [d[i] for i in range(n)])

    def __len__(self) -> int:
        return len(self.color_files)

    @property
    def name(self) -> str:
        return self.path.name

    def color(self, i: int) -> np.ndarray:
        img = read_image(self.color_files[i], depth=False)
        self._check_size(img, self.color_files[i])
        return img

    def depth(self, i: int) -> np.ndarray:
        """Depth of frame i in metres (float32), 0 where the sensor gave none."""
        raw = read_image(self.depth_files[i], depth=True)
        self._check_size(raw, self.depth_files[i])
        return raw.astype(np.float32) / np.float32(self.intrinsics.depth_scale)

    def _check_size(self, img: np.ndarray, path: Path) -> None:
        h, w = img.shape[:2]
        if (w, h) != (self.intrinsics.width, self.intrinsics.height):
            raise CaptureError(
                [
                    f"{path}: image is {w}x{h} but {self.path / 'intrinsics.json'} says "
                    f"{self.intrinsics.width}x{self.intrinsics.height}"
                ]
            )

    def labels(self) -> dict | None:
        """labels/labels.npz as a dict of arrays, or None when the capture has no labels."""
        f = self.path / "labels" / "labels.npz"
        if not f.is_file():
            return None
        if self._labels is None:
            with np.load(f) as z:
                self._labels = {k: z[k] for k in z.files}
        return self._labels

    def object_mask(self, i: int) -> np.ndarray | None:
        """Labelled visible-object mask of frame i (bool, H x W), or None."""
        f = self.path / "labels" / "mask" / f"{i:06d}.png"
        if not f.is_file():
            return None
        return read_image_mask(f)


def read_image_mask(path: Path) -> np.ndarray:
    m = _load_image(path)
    if m.ndim != 2:
        raise CaptureError([f"{path}: mask must be a single-channel png"])
    return m > 0


LABEL_KEYS = {
    "fingertips_px": ("(T, 5, 2) pixel (u, v) of index, middle, ring, little, thumb tips; NaN = unlabelled"),
    "hand_pose": "(T, 26) ground-truth hand pose (synthetic)",
    "object_pose": "(T, 7) ground-truth object pose, position + wxyz, world frame (synthetic)",
    "fingertips_3d": "(T, 5, 3) ground-truth fingertip positions, world frame (synthetic)",
    "contact_frame": "(K,) frame index of each ground-truth hand-object contact (synthetic)",
    "contact_pos": "(K, 3) contact position, world frame (synthetic)",
    "contact_normal": "(K, 3) contact normal, pointing from the hand into the object (synthetic)",
    "contact_force": "(K, 3) contact force on the object, world frame, N (synthetic)",
}


def _check_labels(cap: Path, n: int, size: tuple[int, int]) -> list[str]:
    lab = cap / "labels"
    probs = []
    f = lab / "labels.npz"
    if f.exists():
        try:
            with np.load(f) as z:
                arrays = {k: z[k] for k in z.files}
        except Exception as e:  # noqa: BLE001 - any unreadable archive is one finding
            return [f"{f}: unreadable ({e})"]
        for k in arrays:
            if k not in LABEL_KEYS:
                probs.append(f"{f}: unknown array {k!r} (known: {', '.join(LABEL_KEYS)})")
        want = {
            "fingertips_px": (n, NUM_FINGERTIPS, 2),
            "hand_pose": (n, 26),
            "object_pose": (n, 7),
            "fingertips_3d": (n, NUM_FINGERTIPS, 3),
        }
        for k, shape in want.items():
            if k in arrays and arrays[k].shape != shape:
                probs.append(f"{f}: {k!r} has shape {arrays[k].shape}, expected {shape} for {n} frames")
        ks = [k for k in ("contact_frame", "contact_pos", "contact_normal", "contact_force") if k in arrays]
        if len({len(arrays[k]) for k in ks}) > 1:
            probs.append(f"{f}: contact_* arrays differ in length")
    mdir = lab / "mask"
    if mdir.is_dir():
        for m in sorted(mdir.iterdir()):
            mm = FRAME_RE.match(m.name)
            if not mm or int(mm.group(1)) >= n:
                probs.append(f"{m}: mask of no frame (frames are 000000..{n - 1:06d})")
                continue
            try:
                img = _load_image(m)
            except CaptureError as e:
                probs += e.problems
                continue
            if img.shape[:2] != (size[1], size[0]):
                probs.append(f"{m}: mask is {img.shape[1]}x{img.shape[0]}, images are {size[0]}x{size[1]}")
    return probs


def validate_capture(cap: str | os.PathLike, check_pixels: bool = True) -> list[str]:
    """All problems of one capture folder (empty list = valid)."""
    cap = Path(cap)
    intr, probs = check_intrinsics(cap / "intrinsics.json")
    frames = {}
    for kind in ("color", "depth"):
        d = cap / kind
        if not d.is_dir():
            probs.append(f"{d}: missing folder")
            frames[kind] = {}
            continue
        frames[kind], p = frame_files(d)
        probs += p
        if not frames[kind]:
            probs.append(f"{d}: no frames")
    c, dp = frames["color"], frames["depth"]
    for n in sorted(set(c) - set(dp)):
        probs.append(f"{c[n]}: colour frame without depth ({cap / 'depth' / f'{n:06d}.png'} missing)")
    for n in sorted(set(dp) - set(c)):
        probs.append(f"{dp[n]}: depth frame without colour ({cap / 'color' / f'{n:06d}.png'} missing)")
    nums = sorted(set(c) | set(dp))
    if nums and nums != list(range(len(nums))):
        missing = sorted(set(range(nums[-1] + 1)) - set(nums))
        where = (
            f"missing {', '.join(f'{m:06d}' for m in missing[:5])}" if missing else "not starting at 000000"
        )
        probs.append(f"{cap}: broken frame numbering ({where}{', ...' if len(missing) > 5 else ''})")
    if check_pixels:
        for n in nums:
            for kind, table in (("color", c), ("depth", dp)):
                if n not in table:
                    continue
                try:
                    img = read_image(table[n], depth=kind == "depth")
                except CaptureError as e:
                    probs += e.problems
                    continue
                if intr is not None and (img.shape[1], img.shape[0]) != (intr.width, intr.height):
                    probs.append(
                        f"{table[n]}: image is {img.shape[1]}x{img.shape[0]} but intrinsics.json says "
                        f"{intr.width}x{intr.height}"
                    )
                if kind == "depth" and not img.any():
                    probs.append(f"{table[n]}: depth is zero everywhere")
    if (cap / "labels").is_dir() and intr is not None:
        probs += _check_labels(cap, len(nums), (intr.width, intr.height))
    return probs


def validate_object(obj_dir: str | os.PathLike, check_pixels: bool = True) -> list[str]:
    """All problems of raw/<object>/: its object.yaml and every capture."""
    obj = Path(obj_dir)
    if not obj.is_dir():
        return [f"{obj}: not a folder"]
    data, probs = check_object_yaml(obj / "object.yaml")
    caps = list_captures(obj)
    if not caps:
        probs.append(f"{obj}: no captures (expected sub-folders with color/, depth/ and intrinsics.json)")
    if data is not None:
        if data["name"] != obj.name:
            probs.append(f"{obj / 'object.yaml'}: name {data['name']!r} differs from its folder {obj.name!r}")
        if "mesh" in data:
            if not (obj / data["mesh"]).is_file():
                probs.append(f"{obj / 'object.yaml'}: mesh {data['mesh']!r} not found in {obj}")
            else:
                from hoic.object.model import check_mesh  # trimesh and scipy only when there is a mesh

                probs += check_mesh(obj / data["mesh"])[1]
        if not data["test_captures"]:
            probs.append(
                f"{obj / 'object.yaml'}: 'test_captures' is empty: name at least one capture to "
                "hold out (refinement and metrics run on the test captures)"
            )
        for t in data["test_captures"]:
            if t not in caps:
                probs.append(f"{obj / 'object.yaml'}: test capture {t!r} is not a capture in {obj}")
    for c in caps:
        probs += validate_capture(obj / c, check_pixels=check_pixels)
    return probs


# ----------------------------------------------------------------------------------------- write
def write_png(path: Path, img: np.ndarray) -> None:
    """Write a png atomically (temporary name, then rename). RGB input for colour images."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise RuntimeError(f"could not encode {path}")
    atomic.write_bytes(path, buf.tobytes())


def write_json(path: Path, data: dict) -> None:
    atomic.write_text(path, json.dumps(data, indent=1))


def save_npz(path: str | os.PathLike, **arrays: np.ndarray) -> None:
    """np.savez_compressed, atomically: a killed run never leaves a partial .npz behind."""
    with atomic.atomic_path(path, suffix=".npz") as tmp:  # numpy appends .npz to other names
        np.savez_compressed(tmp, **arrays)
