"""Reference dataset for imitation (the ``package`` stage): the train captures' kinematic (or
ground-truth) motion as clips, with finite-difference velocities, in the simulator's world frame.

File ``work/<obj>/dataset.npz`` (written atomically), F frames in C clips::

    hand_pose     (F, 26)  reference hand pose q~ (CONTRIBUTING.md pose vector), world frame
    object_pose   (F, 7)   reference object pose o~ (position + wxyz of the object frame)
    hand_vel      (F, 26)  root linear velocity (m/s, world), root angular velocity (rad/s,
                           world, from quaternion differences), finger joint rates (rad/s)
    object_vel    (F, 6)   linear velocity of the object frame origin, angular velocity (world)
    clip_start    (C,)     first frame of each clip (index into F)
    clip_length   (C,)     frames per clip
    clip_capture  (C,)     index into ``captures`` of each clip's capture
    frame_index   (F,)     frame number inside its capture
    captures      (S,)     train capture names (str)
    test_captures (U,)     held-out capture names (str): for the refine stage, never trained on
    test_paths    (U,)     their reference files (str)
    fps           ()       reference rate (Hz)
    table_height  ()       world z of the table top (m), NaN = no table
    object_xml    ()       object model (str path)
    source        ()       "kinematic" | "ground_truth"

Velocities are central differences inside a clip (one-sided at its ends); a clip never spans a
lost frame: tracking losses (``lost`` in kinematic.npz) and non-finite rows split clips there.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hoic import geometry, hand
from hoic.capture import CaptureError, read_intrinsics, save_npz

log = logging.getLogger(__name__)
SOURCES = ("kinematic", "heuristic", "ground_truth")


@dataclass
class Reference:
    """Reference motion clips (shapes in the module docstring). ``frame_clip`` and ``clip_end``
    are derived: the clip of every frame and the index of its clip's last frame."""

    hand_pose: np.ndarray
    object_pose: np.ndarray
    hand_vel: np.ndarray
    object_vel: np.ndarray
    clip_start: np.ndarray
    clip_length: np.ndarray
    fps: float
    object_xml: str
    table_height: float | None = 0.0
    clip_capture: np.ndarray | None = None
    frame_index: np.ndarray | None = None
    captures: list[str] = field(default_factory=list)
    test_captures: list[str] = field(default_factory=list)
    test_paths: list[str] = field(default_factory=list)
    source: str = "ground_truth"

    def __post_init__(self):
        self.clip_start = np.asarray(self.clip_start, np.int64)
        self.clip_length = np.asarray(self.clip_length, np.int64)
        F = len(self.hand_pose)
        if self.clip_capture is None:
            self.clip_capture = np.zeros(len(self.clip_start), np.int64)
        if self.frame_index is None:
            self.frame_index = np.arange(F)
        self.frame_clip = np.repeat(np.arange(len(self.clip_start)), self.clip_length)
        self.clip_end = (self.clip_start + self.clip_length - 1)[self.frame_clip]

    @property
    def num_frames(self) -> int:
        return len(self.hand_pose)

    @classmethod
    def from_motion(
        cls,
        hand_pose: np.ndarray,
        object_pose: np.ndarray,
        fps: float,
        object_xml: str,
        table_height: float | None = 0.0,
        lost: np.ndarray | None = None,
        min_clip_frames: int = 2,
        name: str = "motion",
    ) -> Reference:
        """One motion (T frames) -> clips split at lost / non-finite frames, with velocities.
        The refine stage uses this for a test capture (``lost`` from kinematic.npz)."""
        clips = split_clips(hand_pose, object_pose, lost, min_clip_frames)
        if not clips:
            raise CaptureError([f"{name}: no clip of at least {min_clip_frames} tracked frames"])
        return assemble(
            [(0, a, b) for a, b in clips], [(hand_pose, object_pose)], fps, object_xml, table_height, [name]
        )


def runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [a, b) of True in ok (T,)."""
    edges = np.flatnonzero(np.diff(np.r_[0, np.asarray(ok, np.int8), 0]))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def split_clips(
    hand_pose: np.ndarray, object_pose: np.ndarray, lost: np.ndarray | None, min_clip_frames: int
) -> list[tuple[int, int]]:
    """Maximal runs [a, b) of usable frames (not lost, all finite) of at least min_clip_frames."""
    ok = np.isfinite(hand_pose).all(axis=1) & np.isfinite(object_pose).all(axis=1)
    if lost is not None:
        ok &= ~np.asarray(lost, bool)
    return [(a, b) for a, b in runs(ok) if b - a >= min_clip_frames]


def velocities(hand_pose: np.ndarray, object_pose: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Finite-difference velocities of one clip: hand (T, 26) and object (T, 6), module docstring
    conventions. Angular velocities come from quaternion differences in world frame
    (``geometry.angular_velocity_world``), never from differences of rotation parameters."""
    dt = 1.0 / fps
    T = len(hand_pose)
    if T < 2:
        return np.zeros((T, 26)), np.zeros((T, 6))
    hv = np.empty((T, 26))
    hv[:, :3] = np.gradient(hand_pose[:, :3], dt, axis=0)
    hv[:, 3:6] = geometry.angular_velocity_world(geometry.rotvec_to_quat(hand_pose[:, 3:6]), dt)
    hv[:, 6:] = np.gradient(hand_pose[:, 6:], dt, axis=0)
    ov = np.empty((T, 6))
    ov[:, :3] = np.gradient(object_pose[:, :3], dt, axis=0)
    ov[:, 3:] = geometry.angular_velocity_world(object_pose[:, 3:7], dt)
    return hv, ov


def assemble(
    pieces,
    motions,
    fps,
    object_xml,
    table_height,
    captures,
    test_captures=(),
    test_paths=(),
    source="ground_truth",
) -> Reference:
    """Clips ``pieces`` = [(motion index, first frame, end frame)] of ``motions`` =
    [(hand_pose, object_pose)] -> Reference with velocities (finger angles clipped to the joint
    ranges, quaternions normalised)."""
    rng = hand.joint_ranges()
    hp, op, hv, ov, starts, lengths, caps, fidx = [], [], [], [], [], [], [], []
    n = 0
    for cap, a, b in pieces:
        h = np.array(motions[cap][0][a:b], float)
        o = np.array(motions[cap][1][a:b], float)
        # the simulated fingers cannot leave their joint ranges; keep the reference inside too
        h[:, 6:] = np.clip(h[:, 6:], rng[6:, 0], rng[6:, 1])
        o[:, 3:] /= np.linalg.norm(o[:, 3:], axis=1, keepdims=True)
        v_h, v_o = velocities(h, o, fps)
        hp.append(h), op.append(o), hv.append(v_h), ov.append(v_o)
        starts.append(n), lengths.append(b - a), caps.append(cap), fidx.append(np.arange(a, b))
        n += b - a
    return Reference(
        hand_pose=np.concatenate(hp),
        object_pose=np.concatenate(op),
        hand_vel=np.concatenate(hv),
        object_vel=np.concatenate(ov),
        clip_start=np.array(starts),
        clip_length=np.array(lengths),
        fps=float(fps),
        object_xml=str(object_xml),
        table_height=table_height,
        clip_capture=np.array(caps),
        frame_index=np.concatenate(fidx),
        captures=list(captures),
        test_captures=list(test_captures),
        test_paths=[str(p) for p in test_paths],
        source=source,
    )


# Per-frame arrays of the sequence files (kinematic.npz, heuristic.npz, refined.npz,
# labels.npz): key -> trailing shape; each one present must have the frames of hand_pose.
FRAME_ARRAYS: dict[str, tuple[int, ...]] = {
    "hand_pose": (hand.NUM_DOF,),
    "reference_hand_pose": (hand.NUM_DOF,),
    "object_pose": (7,),
    "lost": (),
    "hand_lost": (),
    "object_lost": (),
    "kinematic_lost": (),
    "timestamps": (),
    "fit_residual": (),
    "object_fitness": (),
}


def check_fps(value, path: str | os.PathLike, key: str = "fps") -> float:
    """The frame rate stored in a sequence file: one finite number > 0 (errors name the file and
    the field)."""
    a = np.asarray(value)
    if a.size != 1 or a.dtype.kind not in "iuf":
        raise CaptureError(
            [f"{path}: {key!r} must be one frame rate (a number), got {a.dtype} of shape {a.shape}"]
        )
    fps = float(a.reshape(()))
    if not np.isfinite(fps) or fps <= 0:
        raise CaptureError([f"{path}: {key!r} must be a finite frame rate > 0, got {fps:g}"])
    return fps


def _read_npz(path: Path, missing: str) -> dict[str, np.ndarray]:
    """Every array of an npz file; CaptureError naming it when it is absent (``missing``: why) or
    unreadable."""
    if not path.is_file():
        raise CaptureError([f"{path}: {missing}"])
    try:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except Exception as e:  # noqa: BLE001 - any unreadable archive is one finding
        raise CaptureError([f"{path}: unreadable npz ({e})"]) from None


def read_sequence(
    path: str | os.PathLike,
    hand_key: str = "hand_pose",
    *,
    require_fps: bool = True,
    finite: bool = True,
    min_frames: int = 1,
    missing: str = "not found",
) -> dict[str, np.ndarray]:
    """Every array of a motion sequence file (kinematic.npz, heuristic.npz, refined.npz,
    labels.npz), checked; errors (CaptureError) name the file and the field.

    Checks: ``hand_key`` (T, 26) and object_pose (T, 7) present and numeric, T >= ``min_frames``; the other
    per-frame arrays (``FRAME_ARRAYS``) present have T frames; fps, where present (required with
    ``require_fps``), one finite number > 0 (``check_fps``); world_from_camera, where present, a
    finite 4x4; the poses finite (with ``finite``; else non-finite frames are allowed: the
    package stage splits clips at them) and every finite object quaternion non-zero.

    ``hand_key`` is returned as ``hand_pose`` too; "auto": heuristic.npz's
    ``reference_hand_pose`` (the contact-aware PD reference) where the file has one, else
    ``hand_pose``. ``fps`` comes back as a float. ``missing``: the message when there is no file.
    """
    path = Path(path)
    data = _read_npz(path, missing)
    if hand_key == "auto":
        hand_key = "reference_hand_pose" if "reference_hand_pose" in data else "hand_pose"
    for k in (hand_key, "object_pose", *(("fps",) if require_fps else ())):
        if k not in data:
            raise CaptureError([f"{path}: missing array {k!r}"])
    T = None
    for k in (hand_key, *(k for k in FRAME_ARRAYS if k != hand_key)):
        if k not in data:
            continue
        a = data[k]
        if a.dtype.kind not in "biuf":
            raise CaptureError([f"{path}: {k!r} must be numeric, got {a.dtype}"])
        if T is None:
            T = len(a) if a.ndim else 0
        shape = (T, *FRAME_ARRAYS.get(k, (hand.NUM_DOF,)))
        if a.shape != shape:
            what = f"{T} frames of {hand_key!r}" if a.ndim and a.shape[1:] == shape[1:] else f"{shape}"
            raise CaptureError([f"{path}: {k!r} has shape {a.shape}, expected {what}"])
    if T < min_frames:
        raise CaptureError([f"{path}: {hand_key!r} has {T} frame(s), at least {min_frames} needed"])
    data["hand_pose"] = data[hand_key]
    if "fps" in data:
        data["fps"] = check_fps(data["fps"], path)
    if "world_from_camera" in data:
        w = data["world_from_camera"]
        if w.shape != (4, 4) or w.dtype.kind not in "iuf" or not np.isfinite(w).all():
            raise CaptureError(
                [f"{path}: 'world_from_camera' must be a finite 4x4 matrix, got shape {w.shape}"]
            )
    h, o = data["hand_pose"], data["object_pose"]
    if finite:
        for k, a in ((hand_key, h), ("object_pose", o)):
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
            if bad.size:
                raise CaptureError([f"{path}: frame {bad[0]}: pose is not finite ({k!r}, {bad.size} frames)"])
    qn = np.linalg.norm(o[:, 3:].astype(float), axis=1)
    bad = np.flatnonzero(qn < 1e-6)  # NaN compares False: non-finite frames are not zero
    if bad.size:
        raise CaptureError([f"{path}: frame {bad[0]}: 'object_pose' quaternion is zero"])
    return data


def read_motion(
    path: str | os.PathLike, source: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, float]:
    """(hand_pose (T, 26), object_pose (T, 7), lost (T,) or None, fps) of one capture.

    ``source`` "kinematic": ``path`` = work/<obj>/<cap>/kinematic.npz (hand_pose, object_pose,
    lost, fps). "heuristic": ``path`` = work/<obj>/<cap>/heuristic.npz, the contact-aware
    correction of the kinematic output (``hoic.refine.heuristic``); its ``reference_hand_pose`` (pads
    pressed into the object) is the hand to imitate. "ground_truth": ``path`` =
    raw/<obj>/<cap>/labels/labels.npz (hand_pose, object_pose), fps from the capture's
    intrinsics.json. Files are read by ``read_sequence`` (non-finite frames allowed: clips split
    there)."""
    path = Path(path)
    if source not in SOURCES:
        raise ValueError(f"package source must be one of {SOURCES}, got {source!r}")
    tracked = source in ("kinematic", "heuristic")
    arrays = read_sequence(
        path,
        "reference_hand_pose" if source == "heuristic" else "hand_pose",
        require_fps=tracked,
        finite=False,
        missing="missing",
    )
    h, o = arrays["hand_pose"].astype(float), arrays["object_pose"].astype(float)
    lost = arrays["lost"].astype(bool) if tracked and "lost" in arrays else None
    fps = arrays["fps"] if tracked else read_intrinsics(path.parent.parent / "intrinsics.json").fps
    qn = np.linalg.norm(o[:, 3:], axis=1)
    bad = np.flatnonzero(np.isfinite(qn) & (np.abs(qn - 1.0) > 1e-3))
    if bad.size:
        raise CaptureError(
            [f"{path}: frame {bad[0]}: object quaternion has norm {qn[bad[0]]:.4f}, expected 1"]
        )
    return h, o, lost, fps


def package(
    train: dict[str, str | os.PathLike],
    test: dict[str, str | os.PathLike],
    object_xml: str | os.PathLike,
    out: str | os.PathLike,
    *,
    source: str = "ground_truth",
    table_height: float | None = 0.0,
    min_clip_frames: int = 30,
) -> Reference:
    """Build and write work/<obj>/dataset.npz from the train captures' references.

    Args:
        train / test: capture name -> reference file (``read_motion``); test ones are listed only.
        object_xml: object MJCF the policy is trained with.
        source: "kinematic" | "heuristic" | "ground_truth" (``read_motion``).
        table_height: table top (world z, m) or None.
        min_clip_frames: shorter runs between lost frames are dropped.

    Tracked references (source kinematic / heuristic) come only from the captures the object model
    placed in its canonical frame (``fused_captures`` of the frames.json beside ``object_xml``):
    the others' object poses are off by the registration that failed (the demo banana's two
    mis-tracked captures: 12-22 degrees), so they are no reference.
    """
    frames = Path(object_xml).with_name("frames.json")
    placed = None
    if source != "ground_truth" and frames.is_file():
        placed = json.loads(frames.read_text()).get("fused_captures")
    if placed is not None:
        left = sorted(set(train) - set(placed))
        if left:
            log.warning("%s: %s not used: the object model could not place them", out, ", ".join(left))
        train = {c: p for c, p in train.items() if c in placed}
    motions, pieces, names, fps_all = [], [], [], set()
    for i, (cap, path) in enumerate(sorted(train.items())):
        h, o, lost, fps = read_motion(path, source)
        fps_all.add(fps)
        clips = split_clips(h, o, lost, min_clip_frames)
        dropped = len(h) - sum(b - a for a, b in clips)
        log.info("%s: %d frames -> %d clips (%d frames not used)", cap, len(h), len(clips), dropped)
        motions.append((h, o))
        names.append(cap)
        pieces += [(i, a, b) for a, b in clips]
    if len(fps_all) != 1:
        raise CaptureError([f"{out}: train captures have different frame rates {sorted(fps_all)}"])
    if not pieces:
        raise CaptureError([f"{out}: no clip of at least {min_clip_frames} usable frames in {sorted(train)}"])
    ref = assemble(
        pieces,
        motions,
        fps_all.pop(),
        object_xml,
        table_height,
        names,
        sorted(test),
        [test[k] for k in sorted(test)],
        source,
    )
    far = int(np.sum(np.linalg.norm(ref.hand_pose[:, 3:6], axis=1) > hand.ROOT_ROT_LIMIT))
    if far:
        log.warning(
            "%d reference frames turn the hand root beyond %.1f rad (ball joint limit)",
            far,
            hand.ROOT_ROT_LIMIT,
        )
    save(ref, out)
    log.info(
        "%s: %d clips, %d frames (%.1f s) from %d captures",
        out,
        len(ref.clip_start),
        ref.num_frames,
        ref.num_frames / ref.fps,
        len(names),
    )
    return ref


def save(ref: Reference, out: str | os.PathLike) -> None:
    save_npz(
        out,
        hand_pose=ref.hand_pose,
        object_pose=ref.object_pose,
        hand_vel=ref.hand_vel,
        object_vel=ref.object_vel,
        clip_start=ref.clip_start,
        clip_length=ref.clip_length,
        clip_capture=ref.clip_capture,
        frame_index=ref.frame_index,
        captures=np.array(ref.captures, dtype=str),
        test_captures=np.array(ref.test_captures, dtype=str),
        test_paths=np.array(ref.test_paths, dtype=str),
        fps=np.float64(ref.fps),
        table_height=np.float64(np.nan if ref.table_height is None else ref.table_height),
        object_xml=np.array(str(ref.object_xml)),
        source=np.array(ref.source),
    )


DATASET_KEYS = (
    "hand_pose",
    "object_pose",
    "hand_vel",
    "object_vel",
    "clip_start",
    "clip_length",
    "clip_capture",
    "frame_index",
    "captures",
    "test_captures",
    "test_paths",
    "fps",
    "table_height",
    "object_xml",
    "source",
)


def load(path: str | os.PathLike) -> Reference:
    """Read dataset.npz written by ``package``."""
    path = Path(path)
    d = _read_npz(path, "missing (run the package stage)")
    for k in DATASET_KEYS:
        if k not in d:
            raise CaptureError([f"{path}: missing array {k!r} (re-run the package stage)"])
    fps = check_fps(d["fps"], path)
    th = float(d["table_height"])
    return Reference(
        hand_pose=d["hand_pose"],
        object_pose=d["object_pose"],
        hand_vel=d["hand_vel"],
        object_vel=d["object_vel"],
        clip_start=d["clip_start"],
        clip_length=d["clip_length"],
        fps=fps,
        object_xml=str(d["object_xml"]),
        table_height=None if np.isnan(th) else th,
        clip_capture=d["clip_capture"],
        frame_index=d["frame_index"],
        captures=[str(c) for c in d["captures"]],
        test_captures=[str(c) for c in d["test_captures"]],
        test_paths=[str(c) for c in d["test_paths"]],
        source=str(d["source"]),
    )
