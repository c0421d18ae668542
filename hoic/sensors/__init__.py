"""Real sensors in (Sec. 4.1: the single RGBD camera): camera recordings imported into the raw capture
format (``hoic import``, docs/capture.md, "Importing real recordings").

A reader (``realsense``, ``kinect``, ``folder``) opens a recording as a ``Recording``: the colour
camera's intrinsics and the colour/depth pairs in time order, depth already in the colour camera.
``import_recording`` writes them as raw/<object>/<capture>/ into a temporary folder beside the
output, validates the result (``hoic.capture.validate_capture``) and renames it in at the end, so a
failed import leaves nothing behind. Frames that cannot be used (no partner within the pairing
tolerance, an unreadable image, depth zero everywhere) are counted and named in the summary and in
the capture's import.json, never skipped silently.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hoic.capture import (
    DEFAULT_DEPTH_RANGE,
    CaptureError,
    Intrinsics,
    check_object_yaml,
    read_image,
    validate_capture,
    write_json,
    write_png,
)

DEFAULT_MAX_DT = 0.02  # s: colour and depth further apart than this are no pair (TUM's associate.py)
CAPTURE_NAME = re.compile(r"[A-Za-z0-9_\-]+")  # the Snakefile's {cap} wildcard
IMPORT_JSON = "import.json"


@dataclass
class Recording:
    """A recording opened for import. ``pairs`` yields (colour time in s or None, colour, depth,
    name) in time order, colour as RGB uint8 or an image file, depth as uint16 in the colour camera
    or a png file; ``name`` says which frames they are. ``dropped`` (what: why) and ``fps`` may be
    completed while the pairs are read."""

    path: Path
    kind: str
    intrinsics: Intrinsics
    camera: str  # where the intrinsics come from, for messages
    pairs: Iterator[tuple[float | None, np.ndarray | Path, np.ndarray | Path, str]]
    dropped: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    max_dt: float | None = None  # the pairing tolerance, for readers that pair by time
    fps: float | None = None  # for readers without timestamps


def pair_by_time(tc: np.ndarray, td: np.ndarray, max_dt: float) -> list[tuple[int, int]]:
    """Pairs (colour index, depth index) of the nearest timestamps at most ``max_dt`` apart, each
    frame in one pair at most, closest pairs first (TUM's associate.py); sorted by colour index."""
    tc, td = np.asarray(tc, float), np.asarray(td, float)
    order = np.argsort(td, kind="stable")
    ts = td[order]
    cands = []
    for i, t in enumerate(tc):
        lo, hi = np.searchsorted(ts, t - max_dt, side="left"), np.searchsorted(ts, t + max_dt, side="right")
        cands += [(abs(ts[k] - t), i, int(order[k])) for k in range(lo, hi)]
    used_c, used_d, pairs = set(), set(), []
    for _, i, j in sorted(cands):
        if i not in used_c and j not in used_d:
            used_c.add(i)
            used_d.add(j)
            pairs.append((i, j))
    return sorted(pairs)


# the options of each reader (``hoic import --help``); any other option given is an error
READER_OPTIONS = {
    "bag": ("depth_scale", "max_dt"),
    "mkv": (),
    "folder": ("intrinsics", "depth_scale", "max_dt", "time_unit", "fps"),
}


def pairing_notes(tc: np.ndarray, td: np.ndarray, pairs: list, max_dt: float) -> list[str]:
    """How far apart the paired colour and depth frames are; a warning when a frame whose partner is
    missing could have been paired with its neighbour's partner instead."""
    if not pairs:
        return []
    off = np.abs([tc[i] - td[j] for i, j in pairs]) * 1e3
    notes = [f"colour-depth time offset of the pairs: median {np.median(off):.1f} ms, max {off.max():.1f} ms"]
    interval = float(np.median(np.diff(np.sort(tc)))) * 1e3 if len(tc) > 1 else np.inf
    if max_dt * 1e3 >= interval - off.max():
        notes.append(
            f"pairing tolerance {max_dt * 1e3:g} ms >= frame interval {interval:.1f} ms - largest offset: "
            "a frame whose partner is missing may be paired with its neighbour's (give a smaller --max-dt)"
        )
    return notes


def open_recording(src: str | os.PathLike, **options) -> Recording:
    """The reader for ``src``: a .bag (RealSense), an .mkv (Azure Kinect) or a folder (TUM RGB-D
    lists or color/ + depth/ with timestamped file names)."""
    src = Path(src)
    if not src.exists():
        raise CaptureError([f"{src}: no such file or folder"])
    kind = "folder" if src.is_dir() else src.suffix.lower().lstrip(".")
    if kind not in READER_OPTIONS:
        raise CaptureError(
            [f"{src}: not a recording the import reads (a RealSense .bag, an Azure Kinect .mkv or a folder)"]
        )
    given = {k: v for k, v in options.items() if v is not None}
    if extra := sorted(set(given) - set(READER_OPTIONS[kind])):
        flags = ", ".join("--" + k.replace("_", "-") for k in extra)
        raise CaptureError(
            [f"{src}: {flags} does not apply to a {'folder' if kind == 'folder' else '.' + kind}"]
        )
    if kind == "bag":
        from hoic.sensors.realsense import open_bag as reader
    elif kind == "mkv":
        from hoic.sensors.kinect import open_mkv as reader
    else:
        from hoic.sensors.folder import open_folder as reader
    return reader(src, **given)


def import_recording(src: str | os.PathLike, out: str | os.PathLike, **options) -> dict:
    """Import one recording as the capture folder ``out`` (raw/<object>/<capture>); returns the
    summary that import.json holds. ``options``: depth_scale, max_dt, intrinsics, time_unit, fps
    (see ``hoic import --help``). CaptureError naming the file, with nothing written, on failure."""
    src, out = Path(src), Path(out)
    if not CAPTURE_NAME.fullmatch(out.name):
        raise CaptureError([f"{out}: a capture name has only letters, digits, '_' and '-'"])
    if out.exists() and not (out.is_dir() and not any(out.iterdir())):
        raise CaptureError(
            [f"{out}: already exists (an import never overwrites: remove it or pick a new name)"]
        )
    rec = open_recording(src, **options)
    out.parent.mkdir(parents=True, exist_ok=True)
    for stale in out.parent.glob(f".{out.name}.import-*"):  # left by a killed import
        shutil.rmtree(stale, ignore_errors=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.import-", dir=out.parent))
    try:
        summary = _write(rec, tmp, out)
        probs = validate_capture(tmp)
        if probs:
            raise CaptureError([p.replace(str(tmp), str(out)) for p in probs])
        if out.exists():
            out.rmdir()  # the empty folder a workflow manager may have made
        os.rename(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return summary


def _write(rec: Recording, tmp: Path, out: Path) -> dict:
    intr = rec.intrinsics
    size = (intr.width, intr.height)
    times, n = [], 0
    first_depth = None
    for t, color, depth, name in rec.pairs:
        try:
            c = color if isinstance(color, np.ndarray) else read_image(color, depth=False)
            d = depth if isinstance(depth, np.ndarray) else read_image(depth, depth=True)
        except CaptureError as e:
            rec.dropped.append(f"{name}: {e.problems[0]}")
            continue
        for img, what, src in ((c, "colour", color), (d, "depth", depth)):
            if (img.shape[1], img.shape[0]) != size:
                where = src if isinstance(src, Path) else f"{rec.path}: {name}"
                raise CaptureError(
                    [f"{where}: {what} is {img.shape[1]}x{img.shape[0]} but the colour camera is "
                     f"{size[0]}x{size[1]} ({rec.camera}); depth must be registered to colour"]
                )  # fmt: skip
        if not d.any():
            rec.dropped.append(f"{name}: depth is zero everywhere")
            continue
        if isinstance(color, Path) and color.suffix.lower() in (".jpg", ".jpeg"):
            (tmp / "color").mkdir(exist_ok=True)
            shutil.copyfile(color, tmp / "color" / f"{n:06d}.jpg")  # as recorded: no second compression
        else:
            write_png(tmp / "color" / f"{n:06d}.png", c)
        write_png(tmp / "depth" / f"{n:06d}.png", d)
        if first_depth is None:
            first_depth = d
        times.append(t)
        n += 1
    if n < 2:
        raise CaptureError(
            [f"{rec.path}: {n} usable colour/depth pair(s): a capture needs at least 2 "
             f"({len(rec.dropped)} dropped{': ' + rec.dropped[0] if rec.dropped else ''})"]
        )  # fmt: skip
    if rec.fps is not None:
        fps, fps_from = rec.fps, "the recording's frame rate"
    else:
        fps = 1.0 / float(np.median(np.diff(times)))
        fps_from = "the median interval of the colour timestamps"
        if not (np.isfinite(fps) and fps > 0):
            raise CaptureError(
                [f"{rec.path}: the colour timestamps do not increase ({times[0]}, {times[1]}, ...)"]
            )
    intr = dataclasses.replace(intr, fps=round(fps, 3))
    summary = {
        "source": str(rec.path),
        "format": rec.kind,
        "frames": n,
        "width": intr.width,
        "height": intr.height,
        "fps": intr.fps,
        "fps_from": fps_from,
        "depth_scale": intr.depth_scale,
        "pairing_tolerance_s": rec.max_dt,
        "timestamps_s": times if times[0] is not None else None,
        "dropped": rec.dropped,
        "world_frame": _world_frame(intr, first_depth, out.parent),
        "notes": rec.notes,
    }
    write_json(tmp / IMPORT_JSON, summary)
    write_json(tmp / "intrinsics.json", intr.to_json())  # last, as the synth stage does
    return summary


def _world_frame(intr: Intrinsics, depth: np.ndarray, obj_dir: Path) -> str:
    """Where the world frame (table plane, gravity) will come from, checked on the first frame with
    the tracker's own plane fit when the recording gives none."""
    if intr.world_from_camera is not None:
        return "world_from_camera from the intrinsics file"
    from hoic.tracking.segmentation import backproject, estimate_table_plane

    meta, _ = check_object_yaml(obj_dir / "object.yaml")
    near, far = meta["depth_range"] if meta else DEFAULT_DEPTH_RANGE
    head = (
        "no world_from_camera in the recording: tracking estimates the table plane and the world frame "
        "from the depth (hoic.tracking.segmentation.estimate_table_plane, z = table normal)"
    )
    z = depth.astype(np.float32) / np.float32(intr.depth_scale)
    try:
        plane = estimate_table_plane(z, intr.K, (near, far))
    except ValueError:
        return f"{head}; in frame 0 too few depth points in depth_range [{near:g}, {far:g}] m for a plane"
    pts = backproject(z, intr.K).reshape(-1, 3)
    pts = pts[(pts[:, 2] > near) & (pts[:, 2] < far)]
    on = float(np.mean(np.abs(pts @ plane[:3] + plane[3]) < 0.006))
    return (
        f"{head}; in frame 0: camera {plane[3]:.3f} m above the plane, {100 * on:.0f} % of the points on it"
    )


def find_recordings(obj_dir: str | os.PathLike) -> list[Path]:
    """raw/<object>/recordings/: every .bag, .mkv and sub-folder, by name."""
    rec_dir = Path(obj_dir) / "recordings"
    if not rec_dir.is_dir():
        return []
    return sorted(
        p
        for p in rec_dir.iterdir()
        if not p.name.startswith(".") and (p.is_dir() or p.suffix.lower() in (".bag", ".mkv"))
    )


def capture_name(recording: Path) -> str:
    return recording.name if recording.is_dir() else recording.stem


# ---------------------------------------------------------------------------------- command line
def add_import_options(p) -> None:
    """The options of ``hoic import`` and ``hoic import-all``."""
    p.add_argument(
        "--intrinsics",
        help="folders: Open3D PinholeCameraIntrinsic JSON of the colour camera "
        "(default: the folder's intrinsics.json)",
    )
    p.add_argument(
        "--depth-scale",
        type=float,
        help="depth png value per metre (folders: TUM 5000, else "
        "1000; .bag: overrides the recording's depth unit)",
    )
    p.add_argument("--max-dt", type=float, help=f"pairing tolerance, s (default {DEFAULT_MAX_DT})")
    p.add_argument(
        "--time-unit", choices=("s", "ms", "us", "ns"), help="folders: unit of the file-name timestamps"
    )
    p.add_argument("--fps", type=float, help="folders: file names are frame numbers at this rate")


def import_options(args) -> dict:
    return {k: getattr(args, k) for k in ("intrinsics", "depth_scale", "max_dt", "time_unit", "fps")}


def format_summary(out: Path, s: dict, show: int = 10) -> str:
    lines = [
        f"{out}: {s['frames']} frames from {s['format']} {s['source']} ({s['width']}x{s['height']}, "
        f"depth_scale {s['depth_scale']:g}, {s['fps']:g} fps from {s['fps_from']})"
    ]
    if s["dropped"]:
        tol = f", pairing tolerance {s['pairing_tolerance_s'] * 1e3:g} ms" if s["pairing_tolerance_s"] else ""
        lines.append(f"  dropped {len(s['dropped'])}{tol}:")
        lines += [f"    {d}" for d in s["dropped"][:show]]
        if len(s["dropped"]) > show:
            lines.append(f"    ... {len(s['dropped']) - show} more in {out / IMPORT_JSON}")
    lines.append(f"  world frame: {s['world_frame']}")
    lines += [f"  note: {n}" for n in s["notes"]]
    return "\n".join(lines)
