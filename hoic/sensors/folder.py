"""RGB-D folders with timestamps (depth already registered to colour, the same size):

- TUM RGB-D: rgb.txt and depth.txt list ``timestamp filename`` per line (``#`` comments), depth png
  in 1/5000 m (``--depth-scale`` changes it);
- timestamped files: color/ (or rgb/, image/) <timestamp>.png|jpg and depth/<timestamp>.png, the
  timestamp in seconds (``--time-unit ms|us|ns``), or frame numbers with ``--fps``; depth in mm
  unless ``--depth-scale`` says otherwise.

The camera comes from ``--intrinsics`` (Open3D's PinholeCameraIntrinsic JSON: width, height,
intrinsic_matrix column-major; a raw-format intrinsics.json works too) or the folder's
intrinsics.json. Colour and depth are paired by nearest timestamp (``pair_by_time``).
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from hoic.capture import CaptureError, check_intrinsics
from hoic.sensors import DEFAULT_MAX_DT, Recording, pair_by_time, pairing_notes

COLOR_DIRS = ("color", "rgb", "image")
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
TUM_DEPTH_SCALE = 5000.0
DEPTH_SCALE = 1000.0


def open_folder(
    path: Path,
    intrinsics: str | Path | None = None,
    depth_scale: float | None = None,
    max_dt: float | None = None,
    time_unit: str = "s",
    fps: float | None = None,
) -> Recording:
    max_dt = DEFAULT_MAX_DT if max_dt is None else max_dt
    if (path / "rgb.txt").is_file() and (path / "depth.txt").is_file():
        kind, scale = "TUM RGB-D folder", TUM_DEPTH_SCALE
        colour, dropped_c = _listed(path / "rgb.txt"), []
        depth, dropped_d = _listed(path / "depth.txt"), []
    else:
        cdir = next((path / d for d in COLOR_DIRS if (path / d).is_dir()), None)
        if cdir is None or not (path / "depth").is_dir():
            raise CaptureError(
                [f"{path}: not a recording folder: expected rgb.txt + depth.txt (TUM RGB-D) or color/ + "
                 "depth/ holding <timestamp>.png|jpg files"]
            )  # fmt: skip
        kind, scale = "timestamped folder", DEPTH_SCALE
        colour, dropped_c = _stamped(cdir, (".png", ".jpg", ".jpeg"), time_unit, fps)
        depth, dropped_d = _stamped(path / "depth", (".png",), time_unit, fps)
    for files, where in ((colour, "colour"), (depth, "depth")):
        if not files:
            raise CaptureError([f"{path}: no {where} frames"])
    cam = Path(intrinsics) if intrinsics else path / "intrinsics.json"
    intr = read_camera(cam, depth_scale, scale)
    colour.sort()
    depth.sort()
    tc, td = np.array([t for t, _ in colour]), np.array([t for t, _ in depth])
    pairs = pair_by_time(tc, td, max_dt)
    used_c, used_d = {i for i, _ in pairs}, {j for _, j in pairs}
    ms = f"{max_dt * 1e3:g} ms"
    dropped = dropped_c + dropped_d
    dropped += [f"{f}: no depth frame within {ms}" for i, (_, f) in enumerate(colour) if i not in used_c]
    dropped += [f"{f}: no colour frame within {ms}" for j, (_, f) in enumerate(depth) if j not in used_d]
    frames = ((colour[i][0], colour[i][1], depth[j][1], str(colour[i][1])) for i, j in pairs)
    notes = pairing_notes(tc, td, pairs, max_dt) + ([] if intrinsics else [f"camera from {cam}"])
    return Recording(path, kind, intr, str(cam), frames, dropped, notes, max_dt)


def _listed(txt: Path) -> list[tuple[float, Path]]:
    """TUM's rgb.txt / depth.txt: (timestamp s, file) per line."""
    out = []
    for n, line in enumerate(txt.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = line.split()
        try:
            if len(parts) != 2:
                raise ValueError
            out.append((float(parts[0]), txt.parent / parts[1]))
        except ValueError:
            raise CaptureError(
                [f"{txt}: line {n}: expected 'timestamp filename', got {line.strip()!r}"]
            ) from None
    return out


def _stamped(folder: Path, suffixes: tuple, unit: str, fps: float | None) -> tuple[list, list[str]]:
    """(timestamp s, file) of each <timestamp>.<suffix> in a folder, and the files that are none."""
    out, bad = [], []
    what = "<frame number>" if fps else "<timestamp>"
    for f in sorted(folder.iterdir()):
        try:
            if f.suffix.lower() not in suffixes:
                raise ValueError
            out.append((int(f.stem) / fps if fps else float(f.stem) * TIME_UNITS[unit], f))
        except ValueError:
            bad.append(f"{f}: not a frame (expected {what}{'|'.join(suffixes)})")
    return out, bad


def read_camera(path: Path, depth_scale: float | None, default_scale: float):
    """Intrinsics from an Open3D PinholeCameraIntrinsic JSON (or a raw-format intrinsics.json),
    checked as hoic validate checks intrinsics.json; ``depth_scale`` overrides the file's, which
    overrides ``default_scale``."""
    if not path.is_file():
        raise CaptureError([f"{path}: missing: give --intrinsics (Open3D PinholeCameraIntrinsic JSON)"])
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CaptureError([f"{path}: not valid JSON ({e})"]) from None
    if not isinstance(d, dict):
        raise CaptureError([f"{path}: must be a JSON object"])
    scale = depth_scale or d.get("depth_scale", default_scale)
    d = {**d, "depth_scale": scale, "fps": 30.0}  # the import's fps comes from the timestamps
    with tempfile.TemporaryDirectory() as tmp:  # the validator's checks, messages naming the user's file
        f = Path(tmp) / "intrinsics.json"
        f.write_text(json.dumps(d))
        intr, probs = check_intrinsics(f)
    if probs:
        raise CaptureError([probs[0].replace(str(f), str(path))])
    return intr
