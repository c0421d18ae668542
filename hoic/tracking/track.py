"""Kinematic estimator over one capture, per frame: segmentation -> hand fit -> object ICP + TSDF
(Sec. 4.1). ``FrameTracker`` is the one per-frame estimator: ``track_capture`` (what ``hoic track``
and the Snakemake rule ``track`` call) runs it over a whole capture and writes the files below;
``hoic live`` (``hoic.refine.live.LiveTracker``) runs the same ``FrameTracker.step`` on each frame as it
arrives, so live and offline give the same poses for the same frames.

Per frame (``FrameTracker.step``): segment colour + depth (``segmentation.Segmenter``); fit the hand
first (``hand_tracker``), kept out of the object's model at the object's constant-velocity predicted
pose and told which pixels without depth may be hand (``Segmentation.hand_no_depth``); then step
the object (``object_tracker``). The capture-protocol start pose is tried in the first
``init_frames`` frames. A frame without any depth is flagged lost for both and leaves the trackers
as they were.

Frames are processed at ``process_width`` (640x480 -> 320x240 by taking every second pixel of colour
and depth, so both stay registered and the intrinsics scale exactly). The world frame is the
capture's ``world_from_camera`` or, without one, the table plane fitted in the first usable frame
(``segmentation.estimate_table_plane``; z = table normal, gravity -z), which the output records.

Outputs (written atomically with ``hoic.capture.save_npz``):

* ``track.npz``: hand_pose (T, 26) world; object_pose_local (T, 7) world_from_local, where *local*
  is this capture's own object frame (``object_tracker``); fit_residual (T,) m (median distance of the
  observed hand points to the fitted model); hand_lost, object_lost, lost (T,) bool; object_hidden
  (T,) bool (no object fit, hidden by the hand: the pose inferred from it, ``FrameTracker._carry``); object_fitness
  (T,); timestamps (T,) s; fps; K (3, 3), width, height of the raw images; world_from_camera (4, 4);
  world_estimated (bool); track_fps: frames per second of the processing (segmentation, object
  ICP + TSDF, hand fit; image decoding excluded) per second of the process's CPU time (all
  threads), i.e. on one core whatever else the machine runs; track_fps_wall per wall-clock second.
* ``fusion.npz``: the key frames the object stage fuses in the canonical frame: depth (F, h, w) uint16
  mm (every pixel of a box around the object, zero outside it; processing resolution), mask (F, h, w)
  bool object pixels, camera_from_local (F, 4, 4), frames (F,), K_proc, world_from_camera (the table
  is world z = 0: the object stage carves the space below it);
  and the capture's own TSDF surface: cloud_points / cloud_normals (P, 3), local frame.

Lost frames keep the last good pose (or the first good one, before the hand or object is found) and
are flagged; they are never smoothed over.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoic import geometry
from hoic.capture import Capture, CaptureError, save_npz
from hoic.tracking.hand_tracker import HandTracker
from hoic.tracking.object_tracker import ObjectTracker, hidden_pose
from hoic.tracking.segmentation import (
    Segmentation,
    Segmenter,
    estimate_table_plane,
    table_plane_from_world,
    world_from_table,
)

log = logging.getLogger(__name__)


class TrackingError(CaptureError):
    """A capture that cannot be tracked (the message names the capture and what is missing)."""


def _downsample(img: np.ndarray, stride: int) -> np.ndarray:
    return np.ascontiguousarray(img[::stride, ::stride]) if stride > 1 else img


def _proc_intrinsics(K: np.ndarray, stride: int) -> np.ndarray:
    Kp = K.copy()
    Kp[:2] /= stride  # pixel (i * stride) of the raw image is pixel i of the processed one
    return Kp


def _world_frame(
    cap: Capture, stride: int, Kp: np.ndarray, depth_range, seed: int
) -> tuple[np.ndarray, bool, int]:
    """world_from_camera and whether it was estimated; also returns the frame the plane came from."""
    if cap.intrinsics.world_from_camera is not None:
        return np.asarray(cap.intrinsics.world_from_camera, float), False, -1
    for i in range(min(len(cap), 30)):
        d = _downsample(cap.depth(i), stride)
        try:
            plane = estimate_table_plane(d, Kp, depth_range, seed=seed)
        except ValueError:
            continue
        log.warning(
            "%s: no world_from_camera in intrinsics.json; world frame estimated from the table plane "
            "of frame %d (z = table normal, gravity = -z)",
            cap.path,
            i,
        )
        return world_from_table(plane), True, i
    raise TrackingError(
        [
            f"{cap.path}: no world_from_camera in intrinsics.json and no table plane found in the "
            f"first {min(len(cap), 30)} frames (too few depth points in depth_range)"
        ]
    )


@dataclass
class FrameResult:
    """One frame's estimate (``FrameTracker.step``). Poses are world-frame; a lost hand or object
    keeps its last good pose (flagged), and is None until it is first found."""

    index: int  # frame number in the capture
    hand_pose: np.ndarray | None  # (26,)
    world_from_object: np.ndarray | None  # (4, 4) world_from_local (the capture's own object frame)
    object_pose: np.ndarray | None  # (7,) the same pose as position + quaternion
    hand_lost: bool
    object_lost: bool
    fit_residual: float  # m, median distance of the observed hand points to the fit; NaN without a pose
    object_fitness: float  # ICP inlier share; 0 before the object is first seen
    segmentation: Segmentation | None  # the frame's masks (fusion key frames); None: no depth at all
    object_hidden: bool = False  # no object fit: hidden by the hand, the pose inferred from it
    object_keyframe: bool = True  # may be a fusion key frame (not a fit off the grip: ``grip_fuse_deg``)

    @property
    def lost(self) -> bool:
        return self.hand_lost or self.object_lost


class FrameTracker:
    """The kinematic estimator of one capture, one frame at a time (see the module docstring): the
    segmenter, hand and object trackers and their state, at processing resolution.

    Args:
        capture: the raw capture (intrinsics; its world frame, or the table plane of its first
            usable frame when it has none).
        object_meta: object.yaml (colour hints, depth range).
        seed: the top-level seed; the other keywords are the ``tracking`` config section's
            (``CONFIG_KEYS``; ``FrameTracker.from_config`` picks them out of the whole section).
    """

    CONFIG_KEYS = ("process_width", "init_frames", "segmentation", "hand", "object", "carry")

    def __init__(
        self,
        capture: Capture,
        object_meta: dict,
        *,
        seed: int = 0,
        process_width: int = 320,
        init_frames: int = 45,
        segmentation: dict | None = None,
        hand: dict | None = None,
        object: dict | None = None,  # noqa: A002 - the config section's name
        carry: dict | None = None,
    ):
        intr = capture.intrinsics
        self.capture = capture
        self.stride = max(1, int(round(intr.width / process_width)))
        self.K_proc = _proc_intrinsics(intr.K, self.stride)
        capture.depth(0), capture.color(0)  # a size mismatch with intrinsics.json fails here, naming the file
        depth_range = object_meta["depth_range"]
        hints = object_meta["color_hints"]
        self.world_from_camera, self.world_estimated, _ = _world_frame(
            capture, self.stride, self.K_proc, depth_range, seed
        )
        plane = table_plane_from_world(self.world_from_camera)
        self.seg = Segmenter(
            hints["object_rgb"], hints["hand_rgb"], depth_range, plane, self.K_proc, **(segmentation or {})
        )
        self.height = (intr.height + self.stride - 1) // self.stride
        self.width = (intr.width + self.stride - 1) // self.stride
        self.obj = ObjectTracker(
            self.K_proc, self.width, self.height, self.world_from_camera, seed=seed + 1, **(object or {})
        )
        self.hand = HandTracker(self.K_proc, self.world_from_camera, seed=seed + 2, **(hand or {}))
        self.init_frames = int(init_frames)
        self.frame = 0  # index of the next frame
        self.carry = {"enabled": False, "reach_mm": 120.0, "min_motion_mm": 10.0, **(carry or {})}
        self._hand_prev: np.ndarray | None = None  # the palm's world_from_hand at the last frame
        self._loss: tuple[np.ndarray, np.ndarray] | None = None  # (world_from_hand, world_from_object) at a loss
        # (world_from_hand, world_from_object) of the grip (``_gripped``, ``_regrip``)
        self._grip: tuple[np.ndarray, np.ndarray] | None = None
        self._held = False  # the last fit's weak rotations followed the grip (``_regrip``)

    @classmethod
    def from_config(cls, capture: Capture, object_meta: dict, *, seed: int, tracking: dict) -> FrameTracker:
        """From the whole ``tracking`` config section (keys that only ``track_capture`` reads, such as
        fusion_every or max_frames, are left out)."""
        return cls(
            capture, object_meta, seed=seed, **{k: tracking[k] for k in cls.CONFIG_KEYS if k in tracking}
        )

    def downsample(self, img: np.ndarray) -> np.ndarray:
        """A raw colour or depth image at processing resolution (every ``stride``-th pixel)."""
        return _downsample(img, self.stride)

    def step(self, color: np.ndarray, depth: np.ndarray) -> FrameResult:
        """Track the next frame: colour (h, w, 3) and depth (h, w) m at processing resolution."""
        i = self.frame
        self.frame += 1
        if not depth.any():
            W = None if not self.obj.started else self.obj.world_from_object.copy()
            return FrameResult(
                index=i,
                hand_pose=None if self.hand.pose is None else self.hand.pose.copy(),
                world_from_object=W,
                object_pose=None if W is None else geometry.mat_to_pose(W),
                hand_lost=True,
                object_lost=True,
                fit_residual=np.nan,
                object_fitness=0.0,
                segmentation=None,
            )
        s = self.seg(color, depth)
        # hand first, kept out of the object's model at its predicted pose; then the object
        obj_pts = self.obj.model_points_world(self.obj.predict()) if self.obj.started else None
        obs = self.hand.observe(depth, s.hand, s.object, obj_pts, s.hand_no_depth)
        pose, fr, hand_lost = self.hand.step(obs, allow_protocol=i < self.init_frames)
        uses_hand = self.obj.degenerate_ratio > 0.0 or self.obj.still_tol > 0.0
        hold = self._hand_carried(pose, hand_lost) if uses_hand else None
        grip = self._gripped(pose, hand_lost) if self.obj.grip_ratio > 0.0 else None
        of = self.obj.step(depth, s.object, hold, grip)
        started = self.obj.started
        hidden = False
        if self.carry["enabled"] and started:
            hidden = self._carry(pose, hand_lost, of)
        if self.obj.grip_ratio > 0.0:
            self._regrip(pose, hand_lost, of, grip)
        return FrameResult(
            index=i,
            hand_pose=None if pose is None else pose.copy(),
            world_from_object=of.world_from_object if started else None,
            object_pose=geometry.mat_to_pose(of.world_from_object) if started else None,
            hand_lost=bool(hand_lost),
            object_lost=bool(of.lost) if started else True,
            fit_residual=float(fr.residual) if pose is not None and fr is not None else np.nan,
            object_fitness=float(of.fitness) if started else 0.0,
            segmentation=s,
            object_hidden=hidden,
            object_keyframe=bool(self.obj.grip_agrees),
        )

    def _hand_carried(self, hand_pose, hand_lost: bool) -> np.ndarray | None:
        """The object's last pose moved with the palm since the last frame, when the palm is within
        ``carry.reach_mm`` of it (what the object tracker keeps along the directions its fit does
        not constrain: an object in the hand moves with it); None otherwise (the last pose)."""
        W_hand = None if hand_pose is None or hand_lost else _world_from_palm(hand_pose)
        prev, self._hand_prev = self._hand_prev, W_hand
        if W_hand is None or prev is None or not self.obj.started:
            return None
        W_obj = self.obj.world_from_object
        if np.linalg.norm(W_obj[:3, 3] - prev[:3, 3]) > 1e-3 * self.carry["reach_mm"]:
            return None
        return W_hand @ np.linalg.inv(prev) @ W_obj

    def _gripped(self, hand_pose, hand_lost: bool) -> np.ndarray | None:
        """The pose of the last fit that constrained every rotation (the grip), moved with the palm
        since, when the palm is within ``carry.reach_mm`` of the object (``ObjectTracker.follow_grip``:
        the rotations this frame's fit does not constrain follow it); None otherwise."""
        if hand_pose is None or hand_lost or self._grip is None or not self.obj.started:
            return None
        W_hand = _world_from_palm(hand_pose)
        if np.linalg.norm(self.obj.world_from_object[:3, 3] - W_hand[:3, 3]) > 1e-3 * self.carry["reach_mm"]:
            return None
        return W_hand @ np.linalg.inv(self._grip[0]) @ self._grip[1]

    def _regrip(self, hand_pose, hand_lost: bool, of, grip) -> None:
        """The grip after this frame: kept while the object's pose came from it (its weak rotations
        followed the palm) or the object had no fit of its own (hidden, lost); else this frame's palm
        and object pose (a fit that constrained every rotation, or an object the palm does not hold)."""
        if self.obj.weak_rotations >= 0:  # a frame without a fit (hidden, lost) keeps what the last one said
            self._held = self.obj.grip_followed
        if hand_pose is None or hand_lost or not self.obj.started:
            self._grip, self._held = None, False
        else:
            w = self.obj.weak_rotations
            keep = self.obj.grip_followed or w < 0
            if self._grip is None or not keep:
                self._grip = (_world_from_palm(hand_pose), of.world_from_object.copy())

    def _carry(self, hand_pose, hand_lost: bool, of) -> bool:
        """Hand-object coupling through occlusion (``object_tracker.hidden_pose``): when the object
        has no fit and the tracked hand hides it, sets ``of`` to the inferred pose (still until the
        hand moves, carried with it after); returns whether it did."""
        if not of.lost:
            self._loss = None
            return False
        if hand_pose is None or hand_lost:  # nothing to carry it with: the object keeps its pose
            self._loss = None
            return False
        W_hand = _world_from_palm(hand_pose)
        if self._loss is None:
            self._loss = (W_hand, of.world_from_object.copy())
        W = hidden_pose(*self._loss, W_hand, 1e-3 * self.carry["min_motion_mm"], 1e-3 * self.carry["reach_mm"])
        gripped = self._gripped(hand_pose, hand_lost) if self._held else None
        if gripped is not None:
            # the last fit's weak rotations followed the palm: the object moves with it from the
            # grip on (a turn of the palm moves it too, not only its travel: the mug turned 3 degrees
            # a frame in the hand while the palm had not yet moved min_motion_mm)
            W = gripped
        if W is None:
            return False
        # the object tracker takes the inferred pose, also while it stays: its constant-velocity
        # prediction then says still (leaving the pre-loss velocity in it lost the sphere: object
        # error 8.8 -> 61 mm, measured)
        self.obj.carry(W)
        of.world_from_object, of.lost = W.copy(), False
        return True


def _world_from_palm(hand_pose: np.ndarray) -> np.ndarray:
    """world_from_palm (4, 4) of a hand pose vector (root position, root rotation vector, ...)."""
    W = np.eye(4)
    W[:3, :3] = geometry.rotvec_to_mat(hand_pose[3:6])
    W[:3, 3] = hand_pose[:3]
    return W


def track_capture(
    capture_dir: str | os.PathLike,
    object_meta: dict,
    out_track: str | os.PathLike,
    out_fusion: str | os.PathLike,
    *,
    seed: int = 0,
    process_width: int = 320,
    init_frames: int = 45,
    fusion_every: int = 3,
    log_every: int = 150,
    max_frames: int = 0,
    segmentation: dict | None = None,
    hand: dict | None = None,
    object: dict | None = None,  # noqa: A002 - the config section's name
    carry: dict | None = None,
) -> dict:
    """Track one capture; returns a summary (frames, lost shares, track_fps). Keyword arguments
    other than ``seed`` are the ``tracking`` config section; ``max_frames`` > 0 cuts the capture."""
    cap = Capture.open(capture_dir)
    intr = cap.intrinsics
    name = f"{cap.path.parent.name}/{cap.name}"
    ft = FrameTracker(
        cap,
        object_meta,
        seed=seed,
        process_width=process_width,
        init_frames=init_frames,
        segmentation=segmentation,
        hand=hand,
        object=object,
        carry=carry,
    )
    T = len(cap) if max_frames <= 0 else min(len(cap), max_frames)
    hp, wp = ft.height, ft.width

    hand_pose = np.full((T, 26), np.nan)
    obj_pose = np.full((T, 7), np.nan)
    residual = np.full(T, np.nan)
    fitness = np.zeros(T)
    hand_lost = np.ones(T, bool)
    obj_lost = np.ones(T, bool)
    hidden = np.zeros(T, bool)
    # the object's pixels per frame without the segmentation's opening (a mug's handle), bit-packed:
    # the kinematic rule refits the poses to the finished object model from them (hoic/tracking/refit.py)
    mask_bits = np.zeros((T, (hp * wp + 7) // 8), np.uint8)
    zero_depth: list[int] = []
    fus_depth, fus_mask, fus_pose, fus_frames = [], [], [], []
    t_proc = c_proc = 0.0
    t0 = time.perf_counter()
    for i in range(T):
        color = ft.downsample(cap.color(i))
        depth = ft.downsample(cap.depth(i))
        ts, cs = time.perf_counter(), time.process_time()
        r = ft.step(color, depth)
        if r.segmentation is None:
            zero_depth.append(i)
        else:
            mask_bits[i] = np.packbits(r.segmentation.object_unopened)
        if r.hand_pose is not None:
            hand_pose[i] = r.hand_pose
            residual[i] = r.fit_residual
        hand_lost[i] = r.hand_lost
        if r.world_from_object is not None:
            obj_pose[i] = r.object_pose
            obj_lost[i] = r.object_lost
            fitness[i] = r.object_fitness
            hidden[i] = r.object_hidden
            if not r.object_lost and not r.object_hidden and r.object_keyframe and i % fusion_every == 0:
                fus_depth.append(_roi_depth(depth, r.segmentation.object_shape))
                fus_mask.append(r.segmentation.object_shape)
                fus_pose.append(np.linalg.inv(ft.world_from_camera) @ r.world_from_object)
                fus_frames.append(i)
        t_proc += time.perf_counter() - ts
        c_proc += time.process_time() - cs
        if (i + 1) % log_every == 0 or i + 1 == T:
            el = time.perf_counter() - t0
            log.info(
                "%s: frame %d/%d, %.1f frames/s (processing %.1f per CPU s), ETA %.0f s, hand lost %.1f %%, "
                "object lost %.1f %%",
                name,
                i + 1,
                T,
                (i + 1) / el,
                (i + 1) / max(c_proc, 1e-9),
                el / (i + 1) * (T - i - 1),
                100 * hand_lost[: i + 1].mean(),
                100 * obj_lost[: i + 1].mean(),
            )
    if zero_depth:
        log.warning(
            "%s: depth is zero everywhere in %d frame(s) (%s%s): flagged lost",
            name,
            len(zero_depth),
            ", ".join(f"{cap.depth_files[k].name}" for k in zero_depth[:5]),
            ", ..." if len(zero_depth) > 5 else "",
        )
        if len(zero_depth) == T:
            raise TrackingError([f"{cap.path / 'depth'}: depth is zero everywhere in all {T} frames"])
    if np.isnan(hand_pose).all():
        raise TrackingError(
            [
                f"{cap.path}: the hand was never found in {T} frames (no fit with >= "
                f"{ft.hand.lost_min_points} hand pixels matched the capture protocol: open hand, palm to the "
                f"camera, in the first {init_frames} frames); check color_hints.hand_rgb in object.yaml"
            ]
        )
    if not ft.obj.started:
        raise TrackingError(
            [
                f"{cap.path}: the object was never segmented in {T} frames (fewer than {ft.obj.min_points} "
                f"pixels matched color_hints.object_rgb within depth_range); check object.yaml"
            ]
        )
    hand_pose = _fill_held(hand_pose)
    obj_pose = _fill_held(obj_pose)
    lost = hand_lost | obj_lost
    track_fps = T / max(c_proc, 1e-9)
    cloud = ft.obj.volume.point_cloud()  # the TSDF's surface, extracted once
    save_npz(
        out_fusion,
        depth=np.array(fus_depth, np.uint16).reshape(-1, hp, wp),
        mask=np.array(fus_mask, bool).reshape(-1, hp, wp),
        camera_from_local=np.array(fus_pose).reshape(-1, 4, 4),
        frames=np.array(fus_frames, int),
        K_proc=ft.K_proc,
        world_from_camera=ft.world_from_camera,
        cloud_points=np.asarray(cloud.points),
        cloud_normals=np.asarray(cloud.normals),
    )
    save_npz(
        out_track,
        hand_pose=hand_pose,
        object_pose_local=obj_pose,
        fit_residual=residual,
        hand_lost=hand_lost,
        object_lost=obj_lost,
        object_hidden=hidden,
        lost=lost,
        object_fitness=fitness,
        timestamps=np.arange(T) / intr.fps,
        fps=np.float64(intr.fps),
        K=intr.K,
        width=np.int64(intr.width),
        height=np.int64(intr.height),
        world_from_camera=ft.world_from_camera,
        world_estimated=np.bool_(ft.world_estimated),
        track_fps=np.float64(track_fps),
        track_fps_wall=np.float64(T / max(t_proc, 1e-9)),
        object_mask_bits=mask_bits,
        process_shape=np.array([hp, wp], np.int64),
        process_stride=np.int64(ft.stride),
    )
    summary = {
        "capture": name,
        "frames": T,
        "hand_lost_pct": 100 * hand_lost.mean(),
        "object_lost_pct": 100 * obj_lost.mean(),
        "object_hidden_pct": 100 * hidden.mean(),
        "lost_pct": 100 * lost.mean(),
        "track_fps": track_fps,
        "track_fps_wall": T / max(t_proc, 1e-9),
        "fusion_frames": len(fus_frames),
        "median_residual_mm": 1e3 * float(np.nanmedian(residual)),
    }
    log.info("%s: done: %s", name, summary)
    return summary


def _roi_depth(depth: np.ndarray, mask: np.ndarray, margin: float = 0.5) -> np.ndarray:
    """Depth (uint16 mm) of all pixels in the object's bounding box grown by ``margin`` of its size
    (at least 16 px) on every side, zero elsewhere: the free space around the object that the object
    stage carves with, at a fraction of the storage of whole frames."""
    v, u = np.nonzero(mask)
    out = np.zeros(depth.shape, np.uint16)
    if len(v) == 0:
        return out
    mu = max(16, int(margin * (u.max() - u.min() + 1)))
    mv = max(16, int(margin * (v.max() - v.min() + 1)))
    v0, v1 = max(0, v.min() - mv), min(depth.shape[0], v.max() + mv + 1)
    u0, u1 = max(0, u.min() - mu), min(depth.shape[1], u.max() + mu + 1)
    out[v0:v1, u0:u1] = np.round(depth[v0:v1, u0:u1] * 1000).astype(np.uint16)
    return out


def _fill_held(x: np.ndarray) -> np.ndarray:
    """Rows of NaN (frames before the first good fit) take the first valid row."""
    ok = ~np.isnan(x).any(axis=1)
    if ok.any() and not ok.all():
        x = x.copy()
        x[: np.argmax(ok)] = x[np.argmax(ok)]
        for i in range(1, len(x)):  # NaN later (never expected: poses are held) would be held too
            if not ok[i]:
                x[i] = x[i - 1]
    return x


def load_track(path: str | os.PathLike) -> dict:
    with np.load(Path(path)) as z:
        return {k: z[k] for k in z.files}
